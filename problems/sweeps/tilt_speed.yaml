# Where is the jump feasible under the robot file's joint limits (2.5 N·m, 20 rad/s per joint)?
# Tilt phi over [-pi/18, pi/18] (21 values) times the take-off speed 0.3 ... 1.2 m/s (10 values),
# every combination, for the paper's heuristic, the same with the y_CoM adjustment, and the
# optimizer (which enforces the limits; the heuristic only reports them).
name: tilt_speed
base: paper_tilt_base.yaml
combine: product
axes:
  - field: tilt                         # phi [rad], the first axis: continuation runs along it
    values: {start: -pi/18, stop: pi/18, num: 21}
  - field: takeoff_velocity             # v_CoM(t_to) [m/s]
    values: {start: 0.3, stop: 1.2, num: 10}
variants: [heuristic, heuristic_adjusted, optimized]
