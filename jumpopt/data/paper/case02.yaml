# Miyadaira et al. (2018), Table II, case 2: without the y_CoM adjustment.
name: case02
method: heuristic
robot: ../robots/miyadaira2018.yaml   # Table I (problems/robots/)
tilt: pi/36   # phi [rad]; theta1 = -phi - pi/2 (docs/model.md)
takeoff_velocity: 0.5         # v_CoM(t_to) [m/s], vertical
initial_hip_angle: pi/2       # theta5(t0); theta4 = -theta5
final_hip_angle: pi/4         # theta5(t_to)
com_y: -0.05                  # y_CoM [m], from the toe
adjust_com_y: false
