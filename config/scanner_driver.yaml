# scanner_driver options; every key is documented by: build/bin/helimap-scanner-driver --print-config
source: sim
protocol: ascii
calibration: config/laser_calib.yaml
batch_rate_hz: 20          # thesis: 25 samples per update at 20 Hz
sim:
  world: config/worlds/urban.yaml
  max_range_m: 19.812      # 65 ft overcast
  range_sigma_m: 0.05
  spurious_prob: 0.002
  dropout_prob: 0.01
