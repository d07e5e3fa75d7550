#!/usr/bin/env bash
# Regenerate every committed result under results/ with the installed jumpopt (run from the
# repository root: bash results/regenerate.sh). Takes about 15 minutes on 2 cores, 10 of them
# the robustness campaigns (11 × 200 MuJoCo playbacks).
set -euo pipefail
cd "$(dirname "$0")/.."
J="python -m jumpopt"
# exit 3 means planned, but a plan violates a check of its verdict (the paper's heuristic plans
# do: their ZMP leaves the sole); the results are written all the same
ok3() { "$@" || { code=$?; [ "$code" -eq 3 ] || exit "$code"; }; }

# Tables II-IV of the paper (docs/reproduction.md)
$J reproduce --out results/paper_reproduction

# The optimizer on the paper's ten cases (docs/optimizer.md)
for c in 01 02 03 04 05 06 07 08 09 10; do
  ok3 $J solve problems/optimized/case$c.yaml --out results/optimized/case$c > /dev/null
done

# Heuristic against optimizer, with MuJoCo's verdicts (docs/comparison.md)
for p in flat tilt_10deg; do
  ok3 $J compare problems/compare_$p.yaml --out results/compare/$p \
    --variant optimized_peak:method=collocation,collocation.objective=peak_torque
done

# The whole jump: push-off, flight and landing (docs/full_jump.md)
for p in flat tilt_plus10deg tilt_minus10deg; do
  ok3 $J compare problems/full_jump/$p.yaml --out results/full_jump/$p --variants heuristic \
    --variant "optimized:method=collocation,phases=[pushoff,flight,landing]"
done

# Sweeps (docs/sweeps.md); the per-point folders are not committed. Each sweep starts afresh: a
# folder left by an earlier run would be resumed, its finished points kept, not planned again
for s in paper_tilt optimizer_tilt tilt_speed; do
  rm -rf results/sweeps/$s
  $J sweep problems/sweeps/$s.yaml --out results/sweeps/$s --workers 2 --quiet
done

# MuJoCo (docs/simulation.md)
R=results/simulation
for c in case01 case03; do
  ok3 $J solve problems/paper/$c.yaml --out $R/${c}_heuristic > /dev/null
  ok3 $J solve problems/optimized/$c.yaml --out $R/${c}_optimized > /dev/null
  $J simulate $R/${c}_heuristic || true      # exits 1 when a check fails: the verdicts are data
  $J simulate $R/${c}_optimized || true
done
$J simulate $R/case03_heuristic --flight hold --out $R/case03_heuristic_hold || true
$J simulate $R/case03_heuristic --flight eq39_printed --out $R/case03_heuristic_eq39_printed || true
$J simulate $R/case01_heuristic --friction 0.15 --out $R/case01_heuristic_mu0.15 || true
$J simulate $R/case01_heuristic --friction 0.2 --out $R/case01_heuristic_mu0.2 || true
$J simulate $R/case01_optimized --friction 0.2 --out $R/case01_optimized_mu0.2 || true

# MuJoCo through the whole jump's landing (docs/simulation.md): the optimized whole jumps
for p in flat tilt_plus10deg tilt_minus10deg; do
  python - "$p" <<'PY'
import sys, yaml
from jumpopt.planners import solve
from jumpopt.problem import problem_from_data
name = sys.argv[1]
data = yaml.safe_load(open(f"problems/full_jump/{name}.yaml"))
data.update(robot="miyadaira2018", method="collocation", phases=["pushoff", "flight", "landing"])
solve(problem_from_data(data, name)).write(f"results/simulation/full_jump_{name}_optimized")
PY
  $J simulate results/simulation/full_jump_${p}_optimized || true
done

# Robustness by Monte-Carlo playback (docs/robustness.md): 200 runs per plan, seed 2026
for c in flat tilt_10deg; do
  python - "$c" <<'PY'
import sys
from jumpopt.planners import make_planner
from jumpopt.problem import load_problem
from jumpopt.variants import STANDARD_VARIANTS
case = sys.argv[1]
base = load_problem(f"problems/compare_{case}.yaml")
for variant in STANDARD_VARIANTS:
    if case == "flat" and variant.name == "heuristic_adjusted":
        continue                     # at phi = 0 the adjustment changes nothing: the same plan
    problem = variant.apply(base)
    make_planner(problem.method).solve(problem).write(f"results/robustness/plans/{case}_{variant.name}")
PY
done
# the tilt-robust plans: the optimizer's plan held at the nominal tilt ±1 deg (docs/optimizer.md)
for c in flat tilt_10deg; do
  $J solve problems/tilt_robust/$c.yaml --out results/robustness/plans/${c}_tilt_robust > /dev/null
done
for n in flat_heuristic flat_optimized flat_tilt_robust tilt_10deg_heuristic \
    tilt_10deg_heuristic_adjusted tilt_10deg_optimized tilt_10deg_tilt_robust; do
  rm -rf results/robustness/$n
  $J robustness results/robustness/plans/$n --runs 200 --seed 2026 --workers 2 --out results/robustness/$n
  rm -rf results/robustness/$n/runs       # the per-run records (resumption) are not committed
done
# the tilt error alone: what planning for a range of tilts buys (docs/robustness.md)
for n in flat_optimized flat_tilt_robust tilt_10deg_optimized tilt_10deg_tilt_robust; do
  rm -rf results/robustness/tilt_error_only/$n
  $J robustness results/robustness/plans/$n --runs 200 --seed 2026 --workers 2 \
    --perturb problems/tilt_robust/tilt_error_only.yaml --out results/robustness/tilt_error_only/$n
  rm -rf results/robustness/tilt_error_only/$n/runs
done
