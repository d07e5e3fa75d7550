# Does the y_CoM adjustment (eq. 23) keep the optimizer's torque pattern too? The optimizer starts
# at rest from the heuristic's initial posture, so adjust_com_y moves its start posture exactly as
# it moves the heuristic's. Tilt phi over [-pi/18, pi/18] in 41 steps, two optimizer variants.
name: optimizer_tilt
base: paper_tilt_base.yaml
axes:
  - field: tilt                         # phi [rad]
    values: {start: -pi/18, stop: pi/18, num: 41}
variants:
  - optimized                           # method: collocation, y_CoM = -0.05 m as given
  - name: optimized_adjusted            # the same, from the tilt-adjusted y_CoM of eq. 23
    overrides: {method: collocation, adjust_com_y: true}
