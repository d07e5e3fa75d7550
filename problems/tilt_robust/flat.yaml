# The optimizer's plan of problems/compare_flat.yaml (the paper's jump of Table II, case 3) made to
# hold over a range of tilts: one joint motion whose torques, ZMP margin, friction ratio and
# normal force also hold at the nominal tilt ±1 deg (docs/optimizer.md); the take-off conditions
# hold at the nominal tilt. Compared with the nominal plan in docs/robustness.md:
#   jumpopt solve problems/tilt_robust/flat.yaml --out results/robustness/plans/flat_tilt_robust
name: tilt_robust_flat
method: collocation
robot: ../robots/miyadaira2018.yaml
tilt: 0                       # phi [rad]
takeoff_velocity: 0.5         # v_CoM(t_to) [m/s], vertical
initial_hip_angle: pi/2       # theta5(t0); theta4 = -theta5
final_hip_angle: pi/4         # theta5(t_to)
com_y: -0.05                  # y_CoM [m], from the toe
metrics: {zmp_force_threshold: 0.1}   # the ZMP margin counts while N >= 10 % of M*g
collocation:
  tilt_scenarios: {spread: 1 deg, count: 3}   # phi - 1 deg, phi, phi + 1 deg
