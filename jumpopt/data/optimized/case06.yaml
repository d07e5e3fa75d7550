# Table II, case 6, planned by the optimizer: the same leg, tilt, start posture and take-off
# (v_to = 0.5 m/s, hip at pi/4) as the paper's heuristic, with zero angular momentum at take-off.
name: case06_optimized
method: collocation
robot: ../robots/miyadaira2018.yaml
tilt: pi/18
takeoff_velocity: 0.5
initial_hip_angle: pi/2
final_hip_angle: pi/4
com_y: -0.05                 # the start posture's CoM, as the heuristic's
adjust_com_y: true
friction_coefficient: 0.7
collocation:
  knots: 50
  scheme: trapezoidal
  dynamics: inverse
  objective: torque_squared
  duration: {min: 0.05, max: 0.5}
  final_hip_angle: fixed
  zmp_margin: 0.01           # m, horizontal
  torque_rate_limit: 30.0    # N·m/s
  takeoff_momentum: 0.0
