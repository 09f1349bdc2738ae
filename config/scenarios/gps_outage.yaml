# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# mission_noisy (Q4: the course mission on the Kalman estimate, wind on) with
# the GPS lost for 10 s half-way round the circle, which the mission flies from
# 26.3 s to 61.1 s: the estimator flies through on prediction (IMU and gyro) and
# takes the fixes again when they return (docs/faults.md).
/**:
  ros__parameters:
    scenario:
      name: gps_outage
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
/**/gps:
  ros__parameters:
    faults:
      outage_s: [40.0, 50.0]     # no fix from 40 s to 50 s: status NO_FIX on every fix due
