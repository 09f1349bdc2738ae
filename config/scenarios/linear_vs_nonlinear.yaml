# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q2: hover inputs with an error on gamma_1, fed to the nonlinear plant (and,
# in the graph, to a second plant running the linear model at hover).
/**:
  ros__parameters:
    scenario:
      name: linear_vs_nonlinear
      duration_s: 5.0
      estimator: false
    initial_state: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/controller:
  ros__parameters:
    feedback: open_loop
    open_loop_hover_scale: 1.0
    open_loop_offset: [0.01, 0.0, 0.0, 0.0]
/**/reference:
  ros__parameters:
    trajectory: hover
