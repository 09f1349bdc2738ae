# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# A horizontal circle at 5 m flown on the estimate, no wind: from the ground at
# the origin, a straight climb to the circle's entry point, one lap, and hold.
/**:
  ros__parameters:
    scenario:
      name: circle
      duration_s: 0.0            # 0: until the reference ends
      estimator: true
/**/controller:
  ros__parameters:
    feedback: estimate
/**/reference:
  ros__parameters:
    trajectory: circle
