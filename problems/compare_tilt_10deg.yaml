# The comparison on a 10° slope: the paper's jump of Table II, cases 1 and 6, planned by the
# heuristic without and with the y_CoM adjustment and by the optimizer.
#   jumpopt compare problems/compare_tilt_10deg.yaml --out results/compare/tilt_10deg \
#       --variant optimized_peak:method=collocation,collocation.objective=peak_torque
# ('optimized' minimizes the integral of |tau|^2, the default objective; 'optimized_peak' the sum
# of the joints' peak |tau|; both with the default constraints of CollocationSettings.)
name: compare_tilt_10deg
method: heuristic             # the base; each variant sets its own method (jumpopt/variants.py)
robot: robots/miyadaira2018.yaml
tilt: pi/18                   # phi [rad] = 10 deg: the heel is below the toe (docs/model.md)
takeoff_velocity: 0.5         # v_CoM(t_to) [m/s], vertical
initial_hip_angle: pi/2       # theta5(t0); theta4 = -theta5
final_hip_angle: pi/4         # theta5(t_to)
com_y: -0.05                  # y_CoM [m], from the toe
metrics: {zmp_force_threshold: 0.1}   # the ZMP margin counts while N >= 10 % of M*g
