# Calibration of the thesis' scanning laser rangefinder (docs/formats.md).
# angle = angle0_rad + count * angle_res_rad (yaw about body z, + starboard)
# range = min_range_m + count * range_res_m
angle0_rad: -1.3962634        # count 0 = -80 deg (servo PWM 0.4 ms)
angle_res_rad: 0.0109511      # 160 deg over counts 0..255
angle_counts: 256             # 8-bit A/D of the servo potentiometer
min_range_m: 0.0
range_res_m: 0.05588          # 2.2 in per count: 500 ps timing (thesis eq. 2.1)
max_count: 1023               # the PIC reads 10 bits of the counter (appendix B.3)
max_range_m: 19.812           # 65 ft overcast (45 ft = 13.716 m in bright sun)
sample_rate_hz: 500.0
sweep_rate_hz: 2.0
samples_per_sweep: 250
sweep_pattern: triangle
mount_tilt_down_rad: 0.0
mount_offset_m: [0.6, 0.0, 0.3]   # forward of and below the body origin (FRD)
mount_rpy_rad: [0.0, 0.0, 0.0]
# informational copies (ignored with a warning):
angle0_deg: -80.0
