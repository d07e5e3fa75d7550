# The whole jump: the paper's jump (v_to = 0.5 m/s, hip pi/2 -> pi/4, y_CoM = -0.05 m)
# at tilt -pi/18, with its flight. The heuristic flies its take-off freely (the ankle levelled as
# eq. 39 intends); the optimizer plans push-off, flight and landing together. Regenerate with
#   jumpopt compare problems/full_jump/tilt_minus10deg.yaml --out results/full_jump/tilt_minus10deg \
#       --variants heuristic --variant optimized:method=collocation,phases=[pushoff,flight,landing]
name: full_jump_tilt_minus10deg
robot: ../robots/miyadaira2018.yaml
tilt: -pi/18
takeoff_velocity: 0.5
initial_hip_angle: pi/2
final_hip_angle: pi/4
com_y: -0.05
phases: [pushoff, flight]
flight: {knots: 30, attitude_tolerance: 0.5 deg, cog_margin: 0.01}
landing: {knots: 40, hip_angle: pi/2, com_y: -0.05}
