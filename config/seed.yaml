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
    baro_rate_hz: 10.0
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
# The filter and the gains of the default profile do not fly on this noise: a
# 1 rad attitude and 1 rad/s rate reading at 10 Hz tell the filter almost
# nothing, and whatever part of that noise reaches the estimate the controller
# turns into rotor commands, saturates, leaves the hover model and diverges
# (13-21 m rmse). This profile's own filter and controller settings:
/**/estimator:
  ros__parameters:
    process_sigma:
      # The attitude and rate model is all but exact (the inputs are known, the
      # angular dynamics linear in them): the filter propagates it and lets the
      # 1 rad readings nudge it only slowly. A larger rate noise hands the
      # controller noisy rates; a smaller one cannot follow the ground contact.
      attitude_radps: 0.00001
      rate_radps2: 0.00005
      # The velocity then comes from the attitude through the model; 0.01 m/s^2
      # covers the unmodelled wind force (up to about 0.016 m/s^2 here) and lets
      # the 1 m GPS be averaged over several seconds.
      velocity_mps2: 0.01
      position_mps: 0.003
    # The vehicle starts at rest at the known initial_state. With the default
    # prior (0.5 m, 0.1 rad) the first 1 m and 1 rad readings move the estimate
    # by decimetres and centiradians while it still stands on the ground, and
    # the controller acts on that before it has taken off.
    initial_sigma:
      position_m: 0.01
      velocity_mps: 0.01
      attitude_rad: 0.001
      rate_radps: 0.001
/**/controller:
  ros__parameters:
    # Input weight three times the default profile's (q_diag is the default's):
    # a slower loop at 10 Hz passes less of the estimate's noise to the rotors;
    # the feed-forward still flies the path.
    r_diag: [3.0, 3.0, 3.0, 3.0]
