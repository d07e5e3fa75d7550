"""How robust is a plan: Monte-Carlo playback in MuJoCo under errors of the model and the ground.

Modules, each importing only those listed before it (no cycle):

* :mod:`~jumpopt.robust.spec`: the perturbation spec (validated YAML, documented defaults);
* :mod:`~jumpopt.robust.draw`: per-run seeds and the drawn :class:`Perturbation` of a run;
* :mod:`~jumpopt.robust.runs`: one run, played with :func:`jumpopt.sim.simulate_result` in the
  perturbed world and judged by the simulation's checks (never raises);
* :mod:`~jumpopt.robust.summary`: the success rate with its Wilson interval, the CSV;
* :mod:`~jumpopt.robust.store`: the resumable output folder (one record per run);
* :mod:`~jumpopt.robust.figures`: success against each perturbation, distributions;
* :mod:`~jumpopt.robust.campaign`: :func:`run_robustness`, which drives them.
"""

from .campaign import RobustnessResult, robustness_columns, run_campaign, run_robustness
from .draw import Perturbation, run_seeds
from .spec import PERTURBATIONS, PerturbationSpec, load_spec
from .summary import wilson_interval

__all__ = ["PERTURBATIONS", "Perturbation", "PerturbationSpec", "RobustnessResult", "load_spec",
           "robustness_columns", "run_campaign", "run_robustness", "run_seeds", "wilson_interval"]
