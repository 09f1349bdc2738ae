# Scenario overlay: pass after the profile, e.g.
#   --params-file config/default.yaml --params-file config/scenarios/NAME.yaml
# Q1c: spin up in yaw at constant altitude: gamma_1,3 = hover + 0.5 and
# gamma_2,4 = hover - 0.5 keep the total thrust and give a yaw torque of
# 2b = 0.4 N m, so psi'' = 0.4 / 0.4 = 1 rad/s^2.
/**:
  ros__parameters:
    scenario:
      name: yaw_spin
      duration_s: 5.0
      estimator: false
    initial_state: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/controller:
  ros__parameters:
    feedback: open_loop
    open_loop_hover_scale: 1.0
    open_loop_offset: [0.5, -0.5, 0.5, -0.5]
/**/reference:
  ros__parameters:
    trajectory: hover
