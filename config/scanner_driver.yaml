# scanner_driver options; every key is documented by: build/bin/helimap-scanner-driver --print-config
source: sim
protocol: ascii
calibration: config/laser_calib.yaml
batch_rate_hz: 250         # 2 samples per ScanBatch: a sample waits <= 2 ms for its batch (the thesis: 20 Hz, 25)
filter:
  max_pending: 1           # a no-return ('!') waits for one more record at most, then the sweep model decides
sim:
  world: config/worlds/urban.yaml
  max_range_m: 19.812      # 65 ft overcast
  range_sigma_m: 0.05
  spurious_prob: 0.002
  dropout_prob: 0.01
