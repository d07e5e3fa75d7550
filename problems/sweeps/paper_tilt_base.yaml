# The paper's jump (Table II without the tilt): the base problem of the sweeps in this folder.
name: paper_jump
robot: ../robots/miyadaira2018.yaml   # Table I (problems/robots/)
tilt: 0
takeoff_velocity: 0.5                 # v_CoM(t_to) [m/s], vertical
initial_hip_angle: pi/2               # theta5(t0); theta4 = -theta5
final_hip_angle: pi/4                 # theta5(t_to)
com_y: -0.05                          # y_CoM [m], from the toe
