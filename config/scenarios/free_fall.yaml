# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q1b: free fall from 5 m with the rotors off, then resting on the ground.
/**:
  ros__parameters:
    scenario:
      name: free_fall
      duration_s: 3.0
      estimator: false
    initial_state: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/controller:
  ros__parameters:
    feedback: open_loop
    open_loop_hover_scale: 0.0
    open_loop_offset: [0.0, 0.0, 0.0, 0.0]
/**/reference:
  ros__parameters:
    trajectory: hover
