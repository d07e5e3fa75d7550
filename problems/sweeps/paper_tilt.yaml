# The paper's question (Miyadaira et al. 2018, Tables II-III): how the push-off changes with the
# ground's tilt phi over [-pi/18, pi/18], here in 41 steps, for the paper's heuristic, the heuristic
# with the y_CoM adjustment (eq. 23), and the optimizer. The base problem is the paper's jump.
name: paper_tilt
base:
  name: paper_tilt
  robot: ../robots/miyadaira2018.yaml   # Table I (problems/robots/)
  takeoff_velocity: 0.5                 # v_CoM(t_to) [m/s], vertical
  initial_hip_angle: pi/2               # theta5(t0); theta4 = -theta5
  final_hip_angle: pi/4                 # theta5(t_to)
  com_y: -0.05                          # y_CoM [m], from the toe
axes:
  - field: tilt                         # phi [rad]; theta1 = -phi - pi/2 (docs/model.md)
    values: {start: -pi/18, stop: pi/18, num: 41}
variants: [heuristic, heuristic_adjusted, optimized]
