# quad_ros `seed` profile: the source document's own choices, as an overlay on
# the default profile:
#   --params-file config/default.yaml --params-file config/seed.yaml
# Control period 0.1 s, and zero-mean unit-variance noise on every measured
# channel (GPS position, IMU orientation and specific force, gyro rates).
/**:
  ros__parameters:
    control_rate_hz: 10.0
    # The source samples every measurement once per control period.
    gps_rate_hz: 10.0
    imu_rate_hz: 10.0
    gyro_rate_hz: 10.0
/**/gps:
  ros__parameters:
    sigma_m: [1.0, 1.0, 1.0]
/**/imu:
  ros__parameters:
    orientation_sigma_rad: 1.0
    specific_force_sigma_mps2: 1.0
/**/gyro:
  ros__parameters:
    sigma_radps: 1.0
