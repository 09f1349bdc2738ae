# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q1a: the hover equilibrium, open loop. At rest at (0, 0, 5) with every
# gamma_i = mg/(4k), the vehicle must stay where it is.
/**:
  ros__parameters:
    scenario:
      name: hover
      duration_s: 10.0
      estimator: false
    initial_state: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/controller:
  ros__parameters:
    feedback: open_loop
    open_loop_hover_scale: 1.0
    open_loop_offset: [0.0, 0.0, 0.0, 0.0]
/**/reference:
  ros__parameters:
    trajectory: hover
