# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q4: the course mission flown on the Kalman estimate from GPS, IMU and gyro,
# with the wind of docs/model.md.
/**:
  ros__parameters:
    scenario:
      name: mission_noisy
      duration_s: 0.0            # 0: until the reference ends
      estimator: true
/**/plant:
  ros__parameters:
    wind:
      enabled: true
/**/controller:
  ros__parameters:
    feedback: estimate
/**/reference:
  ros__parameters:
    trajectory: mission
