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
/**/reference:
  ros__parameters:
    trajectory: mission
