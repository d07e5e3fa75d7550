# The comparison on flat ground: the paper's jump (Table II, case 3) planned by the
# heuristic without and with the y_CoM adjustment (identical when flat) and by the optimizer.
#   jumpopt compare problems/compare_flat.yaml --out results/compare/flat \
#       --variant optimized_peak:method=collocation,collocation.objective=peak_torque
# ('optimized' minimizes the integral of |tau|^2, the default objective; 'optimized_peak' the sum
# of the joints' peak |tau|; both with the default constraints of CollocationSettings.)
name: compare_flat
method: heuristic             # the base; each variant sets its own method (jumpopt/variants.py)
robot: robots/miyadaira2018.yaml
tilt: 0                       # phi [rad]
takeoff_velocity: 0.5         # v_CoM(t_to) [m/s], vertical
initial_hip_angle: pi/2       # theta5(t0); theta4 = -theta5
final_hip_angle: pi/4         # theta5(t_to)
com_y: -0.05                  # y_CoM [m], from the toe
metrics: {zmp_force_threshold: 0.1}   # the ZMP margin counts while N >= 10 % of M*g
