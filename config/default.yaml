# quad_ros parameters, `default` profile (docs/parameters.md). An ordinary ROS 2 parameter
# file: pass it with `--ros-args --params-file config/default.yaml`.
# Values every node needs sit under /**; each node's own under /**/<node>.
# The numerical core reads this same file: it is the one source of truth.
#
# The comment of a parameter is its description (`ros2 param describe`): the
# comment on its line, then the comment lines just above it (same indentation,
# no blank line between). It says what the value is, with its unit, so that it
# reads on its own. A comment above a mapping (`vehicle:`) or followed by a
# blank line is a note for this file only. Ranges are not repeated here: they
# come from the validation code; which keys are read-only while running is
# listed once, in quad_ros/core/params/read_only.py (READ_ONLY_KEYS).
/**:
  ros__parameters:
    use_sim_time: true               # nodes run on the simulated time of /clock
    # Vehicle (docs/model.md; the course template's defaults). gamma is a rotor's input,
    # its speed squared; thrust and yaw torque are linear in it.
    vehicle:
      gravity_mps2: 9.8              # gravitational acceleration g, m/s^2
      mass_kg: 0.3                   # vehicle mass m, kg
      arm_length_m: 0.25             # arm length L, centre of mass to each rotor axis, m
      # k: thrust of one rotor per unit of its input gamma (gamma = rotor speed
      # squared), N per unit gamma.
      thrust_coefficient: 1.0
      linear_drag_nspm: 0.2          # k_d: linear translational drag, N s/m
      inertia_kgm2: [1.0, 1.0, 0.4]  # diagonal of the inertia matrix (Ixx, Iyy, Izz), kg m^2
      # b: yaw reaction torque of one rotor per unit of its input gamma
      # (gamma = rotor speed squared), N m per unit gamma.
      yaw_torque_coefficient: 0.2
      gamma_min: 0.0                 # lowest input gamma of each rotor (rotor speed squared; 0 = stopped)
      # Highest input gamma of each rotor (rotor speed squared); above the
      # hover input mg/(4k), or the vehicle cannot hover.
      gamma_max: 1.5
      # Air density rho of the wind force, kg/m^3 (the source writes kg m^2).
      air_density_kgpm3: 1.225
      frontal_area_m2: 0.1           # windward area A of the wind force, m^2
      drag_coefficient: 0.08         # drag coefficient C_D of the wind force, dimensionless
    physics_rate_hz: 1000.0          # plant integration rate: physics steps per second of sim time, Hz
    # Control tick rate, Hz: the controller, estimator and reference run once a
    # tick and the plant publishes its state at it. A whole divisor of physics_rate_hz.
    control_rate_hz: 100.0
    # Sensor rates are shared: the estimator schedules its updates on them. A
    # sensor samples the state the plant publishes once a control tick.

    gps_rate_hz: 10.0                # GPS fix rate, Hz (at most control_rate_hz)
    # IMU sample rate (orientation and specific force), Hz (at most control_rate_hz).
    imu_rate_hz: 100.0
    gyro_rate_hz: 100.0              # gyro sample rate (body rates), Hz (at most control_rate_hz)
    baro_rate_hz: 20.0               # barometer sample rate (static pressure), Hz (at most control_rate_hz)
    # WGS84 origin of the map frame: the GPS reports around it, the estimator
    # converts fixes back with it; the barometer's pressure is that of its
    # altitude plus the height.
    map_datum:
      latitude_deg: 47.397742        # WGS84 latitude of the map frame's origin, deg
      longitude_deg: 8.545594        # WGS84 longitude of the map frame's origin, deg
      altitude_m: 488.0              # WGS84 altitude of the map frame's origin, m
    # Seed of the whole run, combined with each random component's own seed
    # (wind, GPS, IMU, gyro, barometer): one integer reproduces every random stream.
    run_seed: 0
    # Where the vehicle starts, 12 values: position x, y, z (m, world ENU), velocity
    # (m/s, world), roll, pitch, yaw (rad, ZYX Euler) and body rates (rad/s).
    # Shared: the estimator's prior is the known start.
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Distance between vehicles along x when several fly (quad-ros run --vehicles N),
    # m: each starts this far from the last and flies the path moved as far.
    vehicle_spacing_m: 3.0
    scenario:
      name: custom                   # name of the scenario the run plays, set by each scenario overlay
      duration_s: 0.0                # length of the run in sim time, s; 0: until the reference ends
      # Run the sensors (GPS, IMU, gyro, barometer) and the estimator even when the
      # controller does not use the estimate.
      estimator: true

/**/plant:
  ros__parameters:
    model: nonlinear                 # plant dynamics: nonlinear (docs/model.md) | linear (Jacobian at hover)
    # Lockstep: advance a tick only once the graph has answered the last one
    # (true), or pace the ticks by the wall clock (false).
    lockstep: true
    realtime_factor: 1.0             # sim seconds per wall-clock second when lockstep is false, dimensionless
    # Who publishes /clock: own (this plant) | follow (a shared clock node
    # does, for several vehicles on one clock).
    clock: own
    # Start the run by itself once a rotor_cmd publisher and a reader of the
    # ground truth are connected (false: the bringup starts it through ~/start).
    autostart: true
    # Wall time without the tick's command after which the plant offers the tick
    # again (a late joiner or a lost message then costs time, never a stall), s.
    tick_timeout_s: 0.25
    wind:
      enabled: false                 # add the wind force (constant, gust and random parts, docs/model.md)
      constant_mps: [0.02, 0.02, 0.0]  # constant part of the wind velocity, world ENU (x, y, z), m/s
      gradient_t0_s: 20.0            # sim time the gust starts to rise, s
      gradient_t1_s: 30.0            # sim time the gust peaks at gradient_max_mps, s
      gradient_t2_s: 40.0            # sim time the gust has died down again, s
      gradient_max_mps: [1.0, 0.5, 0.0]  # the gust's peak wind velocity, world ENU (x, y, z), m/s
      # Amplitude of the random part of the wind per axis, world ENU (x, y, z),
      # m/s: the random wind stays within +/- half of it.
      random_amplitude_mps: [0.5, 0.5, 0.1]
      random_period_s: 0.1           # how long each random draw of the wind is held, s
      seed: 4                        # seed of the wind's random stream, combined with run_seed

/**/clock:
  ros__parameters:
    # Namespaces of the vehicles whose rotor_cmd the shared clock waits for
    # before each tick ("" = the root namespace); set by the bringup.
    vehicles: [""]

/**/gps:
  ros__parameters:
    sigma_m: [0.5, 0.5, 0.5]         # standard deviation of the GPS position noise, east, north, up, m
    seed: 1                          # seed of the GPS noise stream, combined with run_seed
    # Faults (quad_ros/core/sensors/faults.py). Each window is [start, end) of sim time,
    # in s; equal values (the default [0.0, 0.0]) mean no fault.
    faults:
      # GPS outage window [start, end), s: each fix in it is sent with status
      # NO_FIX, a NaN position and covariance type UNKNOWN; [0.0, 0.0]: none.
      outage_s: [0.0, 0.0]
      # Stuck GPS window [start, end), s: each fix in it repeats the last fix sent
      # before it, stamped anew; [0.0, 0.0]: none.
      stuck_s: [0.0, 0.0]
      bias_s: [0.0, 0.0]             # GPS bias window [start, end) in which bias_m is added, s; [0.0, 0.0]: none
      bias_m: [0.0, 0.0, 0.0]        # offset added to each GPS position in the bias window, east, north, up, m
      # GPS outlier window [start, end), s: every fix in it gets an error of
      # outlier_m in a random direction; [0.0, 0.0]: none.
      outliers_s: [0.0, 0.0]
      outlier_m: 0.0                 # size of the error added to each GPS fix in the outlier window, m

/**/imu:
  ros__parameters:
    # Standard deviation of the IMU orientation noise per Euler angle (roll,
    # pitch, yaw), rad, as an AHRS reports it.
    orientation_sigma_rad: 0.01
    specific_force_sigma_mps2: 0.05  # standard deviation of the IMU specific-force noise per body axis, m/s^2
    seed: 2                          # seed of the IMU noise stream, combined with run_seed
    # Faults (quad_ros/core/sensors/faults.py), windows [start, end) of sim time in s,
    # equal values (the default [0.0, 0.0]) meaning no fault.
    faults:
      # IMU outage window [start, end), s: each sample in it is sent with element 0
      # of the orientation and linear acceleration covariances at -1 (not
      # provided) and default values; [0.0, 0.0]: none.
      outage_s: [0.0, 0.0]
      # Stuck IMU window [start, end), s: each sample in it repeats the last sample
      # sent before it, stamped anew; [0.0, 0.0]: none.
      stuck_s: [0.0, 0.0]
      # IMU bias window [start, end), s, in which orientation_bias_rad and
      # specific_force_bias_mps2 are added; [0.0, 0.0]: none.
      bias_s: [0.0, 0.0]
      # Offset added to the IMU orientation in the bias window, roll, pitch, yaw, rad.
      orientation_bias_rad: [0.0, 0.0, 0.0]
      # Offset added to the IMU specific force in the bias window, body x, y, z, m/s^2.
      specific_force_bias_mps2: [0.0, 0.0, 0.0]
      # IMU outlier window [start, end), s: every sample in it gets errors of
      # orientation_outlier_rad and specific_force_outlier_mps2 in random
      # directions; [0.0, 0.0]: none.
      outliers_s: [0.0, 0.0]
      # Size of the error added to each IMU orientation (roll, pitch, yaw) in the
      # outlier window, rad.
      orientation_outlier_rad: 0.0
      # Size of the error added to each IMU specific force in the outlier window, m/s^2.
      specific_force_outlier_mps2: 0.0

/**/gyro:
  ros__parameters:
    sigma_radps: 0.005               # standard deviation of the gyro noise per body axis, rad/s
    seed: 3                          # seed of the gyro noise stream, combined with run_seed
    # Faults (quad_ros/core/sensors/faults.py), windows [start, end) of sim time in s,
    # equal values (the default [0.0, 0.0]) meaning no fault.
    faults:
      # Gyro outage window [start, end), s: each sample in it is sent with element 0
      # of the angular velocity covariance at -1 (not provided) and zero rates;
      # [0.0, 0.0]: none.
      outage_s: [0.0, 0.0]
      # Stuck gyro window [start, end), s: each sample in it repeats the last sample
      # sent before it, stamped anew; [0.0, 0.0]: none.
      stuck_s: [0.0, 0.0]
      bias_s: [0.0, 0.0]             # gyro bias window [start, end) in which bias_radps is added, s; [0.0, 0.0]: none
      bias_radps: [0.0, 0.0, 0.0]    # offset added to each gyro sample in the bias window, body x, y, z, rad/s
      # Gyro outlier window [start, end), s: every sample in it gets an error of
      # outlier_radps in a random direction; [0.0, 0.0]: none.
      outliers_s: [0.0, 0.0]
      outlier_radps: 0.0             # size of the error added to each gyro sample in the outlier window, rad/s

/**/baro:
  ros__parameters:
    # Standard deviation of the barometer's pressure noise, Pa (> 0: the message
    # reads a variance of 0 as unknown). 1.2 Pa is about 0.1 m of height.
    sigma_pa: 1.2
    # Constant offset of the barometer's pressure, Pa, which the estimator does not
    # know: about -0.087 m of height per Pa at the datum.
    bias_pa: 0.0
    seed: 5                          # seed of the barometer noise stream, combined with run_seed
    # Faults (quad_ros/core/sensors/faults.py), windows [start, end) of sim time in s,
    # equal values (the default [0.0, 0.0]) meaning no fault.
    faults:
      # Barometer outage window [start, end), s: each sample in it is sent with a
      # NaN pressure and a variance of 0 (unknown); [0.0, 0.0]: none.
      outage_s: [0.0, 0.0]
      # Stuck barometer window [start, end), s: each sample in it repeats the last
      # sample sent before it, stamped anew; [0.0, 0.0]: none.
      stuck_s: [0.0, 0.0]
      # Barometer bias window [start, end) in which pressure_bias_pa is added, s;
      # [0.0, 0.0]: none.
      bias_s: [0.0, 0.0]
      pressure_bias_pa: [0.0]        # offset added to each barometer pressure in the bias window, Pa
      # Barometer outlier window [start, end), s: every sample in it gets an error of
      # pressure_outlier_pa, of either sign at random; [0.0, 0.0]: none.
      outliers_s: [0.0, 0.0]
      # Size of the error added to each barometer pressure in the outlier window, Pa.
      pressure_outlier_pa: 0.0

/**/estimator:
  ros__parameters:
    # Estimator: kf (linear Kalman filter, hover model) | ekf (extended, nonlinear model).
    filter: kf
    # Fuse the IMU specific force (it reads the drag, hence the velocity);
    # false: GPS position, IMU orientation and gyro rates only.
    use_specific_force: true
    # Fuse the barometer's height (one value, the ISA pressure inverted; its
    # constant offset bias_pa is unknown to the filter). Off until many runs
    # show the estimate is better with it.
    use_baro: false
    clamp_to_ground: true            # keep the estimate at z >= 0: the vehicle never goes below the ground
    # Ground contact: the filter knows when the vehicle rests on the ground (its
    # height, velocity, roll, pitch and rates held at zero, the accelerometer reading
    # the ground's support): from the start when it starts there, and from when its
    # rotors idle near the ground, until their thrust can lift it again.
    ground_contact:
      enabled: true                  # use the ground contact model; false: the filter always assumes flight
      # Estimated height at or below which idle rotors (every rotor at gamma_min)
      # mean the vehicle rests on the ground, m.
      height_m: 0.1
    # Process noise: white-noise densities on each state group's derivative, the
    # standard deviation of the random walk each drives in one second (unit/sqrt(Hz)).
    # Q per period is the exact integral through the hover dynamics (Van Loan).
    process_sigma:
      # Process noise on the position, m/s/sqrt(Hz): unmodelled velocity. p' = v is
      # exact; this is the slack that lets the GPS pull the position back when the
      # velocity is biased: the wind force reaches the accelerometer too and reads as
      # drag, about 0.02 m/s of velocity error at the peak gust. Smaller averages the
      # GPS longer (better landing), larger follows the gust's bias sooner (better
      # tracking in the wind): 0.02 balances the two.
      position_mps: 0.02
      # Process noise on the velocity, m/s^2/sqrt(Hz): unmodelled acceleration
      # (the wind force, the quadratic air drag the hover model leaves out: up to
      # about 0.02 m/s^2 here). Tuned over seeds 0-99 of mission_noisy in both
      # filter configurations (docs/results.md, "Tuning"): 0.1 let the 9x12 C filter's velocity
      # wander with each GPS fix (estimate rmse 0.171 m), 0.01 averages the GPS over
      # seconds (0.096 m) and is as good with the specific force.
      velocity_mps2: 0.01
      # Process noise on the Euler angles, rad/s/sqrt(Hz): unmodelled Euler rate.
      attitude_radps: 0.01
      # Process noise on the body rates, rad/s^2/sqrt(Hz): unmodelled angular
      # acceleration. 0.007 makes the gyro's innovations as large as the filter
      # expects (ANIS inside its band at 87 % of the steps; 26 % at 0.02).
      rate_radps2: 0.007
    # Standard deviations of the initial state, per group.
    initial_sigma:
      # Standard deviation of the initial position estimate per axis, m. The
      # vehicle starts on the ground at the known initial_state: a wide prior lets
      # the first GPS fixes move the estimate by decimetres while it still stands there.
      position_m: 0.02
      velocity_mps: 0.5              # standard deviation of the initial velocity estimate per axis, m/s
      attitude_rad: 0.1              # standard deviation of the initial Euler angle estimate per angle, rad
      rate_radps: 0.1                # standard deviation of the initial body rate estimate per axis, rad/s
    # Innovation gates (docs/faults.md), as a flight estimator gates each fusion:
    # an update whose normalised innovation squared is above the chi-square
    # quantile of its dimension, at the probability that a normal value lies
    # within the gate's number of standard deviations, is rejected and the filter
    # predicts through it. 5 standard deviations: a good reading is refused with
    # a chance of 5.7e-7 (NIS above 31.8 for three values); from 38 on, no gate.
    innovation_gate:
      gps_sd: 5.0                    # gate of the GPS position update, in standard deviations
      orientation_sd: 5.0            # gate of the IMU orientation update, in standard deviations
      # Gate of the IMU specific-force update, in standard deviations. The filter
      # knows when the vehicle rests on the ground (ground_contact), where the
      # accelerometer reads the ground's support; in flight the wind it does not
      # model keeps the NIS under about 25 in the shipped runs.
      specific_force_sd: 5.0
      gyro_sd: 5.0                   # gate of the gyro rate update, in standard deviations
      baro_sd: 5.0                   # gate of the barometric height update, in standard deviations
    # Reset timeout, s: once a channel (GPS, IMU orientation or specific force,
    # gyro) has had nothing fused for this long, the next reading its gate refuses
    # makes the filter forget the states it reads (the GPS: position and velocity)
    # and try it again, as PX4 EKF2 resets to the GPS: a filter that drifted while
    # it refused its sensors must not lock itself out (docs/faults.md).
    reset_timeout_s: 1.0

/**/controller:
  ros__parameters:
    # Control law (quad_ros/core/control/): lqr (full-state feedback around the
    # feed-forward, gain from method) | se3 (geometric tracking on SE(3), gains se3.*).
    law: lqr
    # LQR gain design: lqr (discrete LQR, control.dlqr) | place (pole placement, control.place).
    method: lqr
    # What the controller feeds back: estimate (the estimator's odometry) |
    # ground_truth (the plant's state) | open_loop (fixed inputs, no feedback).
    feedback: estimate
    # Open loop: factor on the hover input mg/(4k) of every rotor, dimensionless;
    # gamma_i = open_loop_hover_scale * mg/(4k) + open_loop_offset[i] (Q1).
    open_loop_hover_scale: 1.0
    # Open loop: input gamma added to each rotor's (4 values, rotors 1-4) after the
    # scaled hover input, in units of gamma (rotor speed squared).
    open_loop_offset: [0.0, 0.0, 0.0, 0.0]
    # Add thrust and attitude from the setpoint's acceleration to the feedback.
    use_feed_forward: true
    # Landing (quad_ros/core/control/landing.py). The vehicle meets the ground where its
    # estimate is wrong by, centimetres before or after the setpoint does; from that
    # first contact on, the thrust must not lift it again.
    landing:
      # Height reference below a setpoint resting on the ground, m: the vehicle is
      # pushed onto the ground instead of hovering a hair above it.
      press_m: 0.05
      # Height (of the setpoint or of the feedback) below which a descending setpoint
      # (and one resting on the ground) keeps the collective thrust between
      # weight - k_d * max_descent_speed_mps and the weight, m: the vehicle never
      # climbs back wherever the ground comes, nor sinks faster than
      # max_descent_speed_mps. Above the estimate's height error (a few cm): the
      # vehicle may touch down before its setpoint does.
      descent_height_m: 0.3
      # Fastest descent of the landing band, m/s: its lowest thrust is the weight
      # less the linear drag at this speed, which that drag then balances.
      max_descent_speed_mps: 0.12
      # Estimated height at or below which, with the setpoint resting on the ground,
      # the vehicle may count as landed, m.
      touchdown_height_m: 0.05
      # Estimated vertical speed (either way) at or below which, with the setpoint
      # resting on the ground, the vehicle may count as landed, m/s.
      touchdown_speed_mps: 0.1
      # How long the estimate must look landed, with the setpoint on the ground,
      # before the rotors idle, s: time for a vehicle still in the air to come
      # down at max_descent_speed_mps from the estimate's height error.
      touchdown_hold_s: 1.0
    # LQR state weights, the diagonal of Q (12: position, velocity, Euler angles,
    # body rates), for method lqr. The height weight is lower than the horizontal
    # ones: the landing presses the height reference 5 cm below the ground, and when
    # the estimate reaches the ground before the vehicle does, that press is pure
    # downward push (z gain x 5 cm): 1.0 m/s^2 with a weight of 10, 0.3 m/s^2 with 1
    # (the landing band then holds the descent to landing.max_descent_speed_mps).
    # In flight the height error comes from the estimate, not from this gain (on
    # ground truth the mission's rmse stays 0.024 m).
    q_diag: [10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1]
    r_diag: [1.0, 1.0, 1.0, 1.0]     # LQR input weights, the diagonal of R (4 rotors), for method lqr
    # Closed-loop poles for method place: 12 distinct poles in the discrete
    # z-plane, inside the unit circle.
    poles: [0.90, 0.905, 0.91, 0.915, 0.92, 0.925, 0.93, 0.935, 0.94, 0.945, 0.95, 0.955]
    # Geometric tracking on SE(3) (law se3, quad_ros/core/control/se3.py): the force
    # m(-kp e_p - kd e_v + a_d + g z) + k_d v_d sets the thrust and the body z axis,
    # the attitude loop turns the body onto it. Tuned on seeds 0-9 of mission_noisy:
    # on the estimate the tracking error is mostly the estimate's (about 0.09 m), and
    # stiffer gains win a millimetre or two there while they feed its noise to the
    # rotors. These track as well as the LQR on the estimate, better on ground truth
    # (mission: rmse 0.015 m against 0.024 m), and no rotor command reaches a limit.
    se3:
      # SE(3) position gain (x, y, z): acceleration per m of position error, 1/s^2.
      # Horizontal 2 (natural frequency 1.4 rad/s with kd_position), vertical 4.
      kp_position: [2.0, 2.0, 4.0]
      # SE(3) velocity gain (x, y, z): acceleration per m/s of velocity error, 1/s;
      # the drag adds k_d/m = 0.67 1/s of its own.
      kd_position: [3.0, 3.0, 4.0]
      # SE(3) attitude gain (body x, y, z): angular acceleration per rad of attitude
      # error, rad/s^2 per rad. The inertia (1 kg m^2 about x and y) leaves at most
      # about 0.37 rad/s^2 of roll or pitch acceleration within the rotor limits: 12
      # spends it on a 0.03 rad error (at 16 the first estimate's roll noise, on the
      # ground before take-off, drove a rotor to its limit).
      kp_attitude: [12.0, 12.0, 4.0]
      # SE(3) body-rate gain (body x, y, z): angular acceleration per rad/s of rate
      # error, 1/s (critical damping with kp_attitude: 2 sqrt(kp)).
      kd_attitude: [7.0, 7.0, 4.0]

/**/reference:
  ros__parameters:
    trajectory: mission              # path to fly: mission (the course path) | hover (hold a point) | circle
    offset_m: [0.0, 0.0, 0.0]        # the whole path moved by this (one vehicle of several), world ENU, m
    yaw_rad: 0.0                     # heading held throughout, rad (ENU: 0 faces east)
    # The course path (docs/model.md, "Paths"). Every leg starts and ends at rest; speed ramps
    # are raised cosines with peak acceleration max_acceleration_mps2 (on the
    # circle, tangential plus centripetal stays within it).
    mission:
      start_m: [0.0, 0.0, 0.0]       # mission: where the path starts, world ENU, m
      climb_to_m: [0.0, 0.0, 5.0]    # mission: point of the first climb, world ENU, m
      hold_s: 5.0                    # mission: hover time at climb_to_m before moving on, s
      circle_center_m: [0.0, 0.0, 5.0]  # mission: centre of the circle, world ENU, m
      circle_radius_m: 2.5           # mission: radius of the circle, m
      # Mission: circle's axis, a direction (any length); flown counter-clockwise seen from
      # its tip.
      circle_axis: [1.0, 0.0, 0.0]
      # Mission: direction from the centre to the circle's entry point (any length,
      # perpendicular to circle_axis); entry = centre + radius * direction.
      circle_start_direction: [0.0, 1.0, 0.0]
      circle_laps: 1.0               # mission: laps flown on the circle (a fraction is allowed)
      after_circle_m: [2.5, 2.5, 2.5]  # mission: point flown to after the circle, world ENU, m
      # Mission: landing point, reached from after_circle_m at descent speed, world ENU, m.
      landing_m: [2.5, 2.5, 0.0]
      # Mission: time spent on the ground at the end so the controller settles, s.
      final_hold_s: 3.0
      cruise_speed_mps: 0.5          # mission: top speed of every leg and on the circle, m/s
      max_acceleration_mps2: 0.25    # mission: peak acceleration of the speed ramps, m/s^2
      descent_speed_mps: 0.1         # mission: speed of the final descent to landing_m, m/s
    hover:
      position_m: [0.0, 0.0, 5.0]    # hover: the point held, world ENU, m
      duration_s: 20.0               # hover: how long the point is held, s
    # Horizontal circle at z = center_m[2], counter-clockwise seen from above,
    # entered at center + (radius, 0, 0) after a straight approach from start_m.
    circle:
      start_m: [0.0, 0.0, 0.0]       # circle: where the approach to the circle starts, world ENU, m
      center_m: [0.0, 0.0, 5.0]      # circle: centre of the horizontal circle, world ENU, m
      radius_m: 2.0                  # circle: radius, m
      speed_mps: 0.5                 # circle: top speed on the approach and the circle, m/s
      laps: 1.0                      # circle: laps flown (a fraction is allowed)
      max_acceleration_mps2: 0.25    # circle: peak acceleration of the speed ramps, m/s^2
