# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q3: the course mission with full-state feedback on ground truth, no wind.
/**:
  ros__parameters:
    scenario:
      name: mission
      duration_s: 0.0            # 0: until the reference ends
      estimator: false
/**/controller:
  ros__parameters:
    feedback: ground_truth
    landing:
      # On ground truth the height is exact: the landing band (thrust at most the
      # weight) need only start 5 mm up, a tenth of a second before the contact,
      # so the vehicle flares down with its setpoint until then.
      descent_height_m: 0.005
/**/reference:
  ros__parameters:
    trajectory: mission
