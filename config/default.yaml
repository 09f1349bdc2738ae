# quad_ros parameters, `default` profile (SPEC §3). An ordinary ROS 2 parameter
# file: pass it with `--ros-args --params-file config/default.yaml`.
# Values every node needs sit under /**; each node's own under /**/<node>.
# The numerical core reads this same file: it is the one source of truth.
/**:
  ros__parameters:
    use_sim_time: true
    # Vehicle (SPEC §2; the course template's defaults).
    vehicle:
      gravity_mps2: 9.8
      mass_kg: 0.3
      arm_length_m: 0.25
      thrust_coefficient: 1.0        # k: thrust N per unit gamma (gamma = rotor speed squared)
      linear_drag_nspm: 0.2          # k_d: N s/m
      inertia_kgm2: [1.0, 1.0, 0.4]  # diagonal of I
      yaw_torque_coefficient: 0.2    # b: N m per unit gamma
      gamma_min: 0.0
      gamma_max: 1.5
      air_density_kgpm3: 1.225       # rho (the source says kg m^2: it is kg/m^3)
      frontal_area_m2: 0.1           # A
      drag_coefficient: 0.08         # C_D of the wind force
    physics_rate_hz: 1000.0
    control_rate_hz: 100.0           # controller, estimator and reference
    # Sensor rates are shared: the estimator schedules its updates on them.
    gps_rate_hz: 10.0
    imu_rate_hz: 100.0
    gyro_rate_hz: 100.0
    # WGS84 origin of the map frame: the GPS reports around it, the estimator
    # converts fixes back with it.
    map_datum:
      latitude_deg: 47.397742
      longitude_deg: 8.545594
      altitude_m: 488.0
    run_seed: 0                      # combined with each random component's own seed
    # Where the vehicle starts (shared: the estimator's prior is the known start).
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Several vehicles (quad-ros run --vehicles N) start this far apart along x,
    # each flying the scenario's path moved by the same amount.
    vehicle_spacing_m: 3.0
    scenario:
      name: custom                   # set by each scenario overlay
      duration_s: 0.0                # 0: until the reference ends
      estimator: true

/**/plant:
  ros__parameters:
    model: nonlinear                 # nonlinear | linear (Jacobian at hover)
    lockstep: true                   # advance only when the graph answered the last tick
    realtime_factor: 1.0             # wall-clock pacing when lockstep is false
    clock: own                       # own: publish /clock | follow: a shared clock node does
    autostart: true                  # start by itself once a command publisher and a truth reader are connected
    tick_timeout_s: 0.5              # wall s without the tick's command before the tick is offered again
    wind:
      enabled: false
      constant_mps: [0.02, 0.02, 0.0]
      gradient_t0_s: 20.0
      gradient_t1_s: 30.0
      gradient_t2_s: 40.0
      gradient_max_mps: [1.0, 0.5, 0.0]
      random_amplitude_mps: [0.5, 0.5, 0.1]
      random_period_s: 0.1           # how often U(0,1) is drawn again
      seed: 4

/**/clock:
  ros__parameters:
    vehicles: [""]                   # namespaces whose rotor_cmd it waits for (set by the bringup)

/**/gps:
  ros__parameters:
    sigma_m: [0.5, 0.5, 0.5]         # east, north, up
    seed: 1

/**/imu:
  ros__parameters:
    orientation_sigma_rad: 0.01      # per Euler angle, as an AHRS reports it
    specific_force_sigma_mps2: 0.05  # per body axis
    seed: 2

/**/gyro:
  ros__parameters:
    sigma_radps: 0.005
    seed: 3

/**/estimator:
  ros__parameters:
    filter: kf                       # kf (linear, hover model) | ekf (nonlinear model)
    use_specific_force: true         # fuse the IMU specific force (it reads the drag, hence the velocity)
    clamp_to_ground: true            # keep the estimate at z >= 0: the vehicle never goes below ground
    # Process noise: white-noise densities on each state group's derivative, the
    # standard deviation of the random walk each drives in one second (unit/sqrt(Hz)).
    # Q per period is the exact integral through the hover dynamics (Van Loan).
    process_sigma:
      # Unmodelled velocity, m/s/sqrt(Hz). p' = v is exact; this is the slack that lets
      # the GPS pull the position back when the velocity is biased: the wind force reaches
      # the accelerometer too and reads as drag, about 0.02 m/s of velocity error at the
      # peak gust. Smaller averages the GPS longer (better landing), larger follows the
      # gust's bias sooner (better tracking in the wind): 0.02 balances the two.
      position_mps: 0.02
      velocity_mps2: 0.1             # unmodelled acceleration (wind, linearisation), m/s^2/sqrt(Hz)
      attitude_radps: 0.01           # unmodelled Euler rate, rad/s/sqrt(Hz)
      rate_radps2: 0.02              # unmodelled angular acceleration, rad/s^2/sqrt(Hz)
    # Standard deviations of the initial state, per group.
    initial_sigma:
      # The vehicle starts on the ground at the known initial_state: a wide prior lets
      # the first GPS fixes move the estimate by decimetres while it still stands there.
      position_m: 0.02
      velocity_mps: 0.5
      attitude_rad: 0.1
      rate_radps: 0.1

/**/controller:
  ros__parameters:
    method: lqr                      # lqr (control.dlqr) | place (control.place)
    feedback: estimate               # estimate | ground_truth | open_loop
    # Open loop (Q1): gamma_i = open_loop_hover_scale * mg/(4k) + open_loop_offset[i].
    open_loop_hover_scale: 1.0
    open_loop_offset: [0.0, 0.0, 0.0, 0.0]
    use_feed_forward: true           # thrust and attitude from the setpoint's acceleration
    # LQR weights, diagonal of Q (12, state) and R (4, input). The height weight is
    # lower than the horizontal ones: the landing presses the height reference 5 cm
    # below the ground, and when the estimate reaches the ground before the vehicle
    # does, that press is pure downward push (z gain x 5 cm): 1.0 m/s^2 with a weight
    # of 10, 0.3 m/s^2 with 1, so a vehicle still 5 cm up meets the ground at about
    # 0.18 m/s instead of 0.32 m/s. In flight the height error comes from the estimate,
    # not from this gain (on ground truth the mission's rmse stays 0.024 m).
    q_diag: [10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
    r_diag: [1.0, 1.0, 1.0, 1.0]
    # Closed-loop poles (12) for method: place, discrete z-plane.
    poles: [0.90, 0.905, 0.91, 0.915, 0.92, 0.925, 0.93, 0.935, 0.94, 0.945, 0.95, 0.955]

/**/reference:
  ros__parameters:
    trajectory: mission              # mission | hover | circle
    offset_m: [0.0, 0.0, 0.0]        # the whole path moved by this (one vehicle of several)
    yaw_rad: 0.0                     # heading held throughout (ENU: 0 faces east)
    # The course path (SPEC §4). Every leg starts and ends at rest; speed ramps
    # are raised cosines with peak acceleration max_acceleration_mps2 (on the
    # circle, tangential plus centripetal stays within it).
    mission:
      start_m: [0.0, 0.0, 0.0]
      climb_to_m: [0.0, 0.0, 5.0]
      hold_s: 5.0                    # hover at climb_to_m before moving on
      circle_center_m: [0.0, 0.0, 5.0]
      circle_radius_m: 2.5
      circle_axis: [1.0, 0.0, 0.0]   # flown counter-clockwise seen from the axis tip
      circle_start_direction: [0.0, 1.0, 0.0]  # entry point = centre + radius * this
      circle_laps: 1.0
      after_circle_m: [2.5, 2.5, 2.5]
      landing_m: [2.5, 2.5, 0.0]     # reached at rest from after_circle_m at descent speed
      final_hold_s: 3.0              # stay on the ground so the controller settles
      cruise_speed_mps: 0.5
      max_acceleration_mps2: 0.25
      descent_speed_mps: 0.1
    hover:
      position_m: [0.0, 0.0, 5.0]
      duration_s: 20.0
    # Horizontal circle at z = center_m[2], counter-clockwise seen from above,
    # entered at center + (radius, 0, 0) after a straight approach from start_m.
    circle:
      start_m: [0.0, 0.0, 0.0]
      center_m: [0.0, 0.0, 5.0]
      radius_m: 2.0
      speed_mps: 0.5
      laps: 1.0
      max_acceleration_mps2: 0.25
