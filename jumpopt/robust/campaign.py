"""A robustness campaign: N runs of one plan under drawn perturbations, in worker processes or on
Dask, resumable, summarised in ``robustness.json``, ``robustness.csv`` and two figures.

:func:`run_robustness` is the one call (the ``jumpopt robustness`` command is a thin layer over
it). The plan is never changed: every run plays it in a perturbed world
(:class:`jumpopt.sim.disturbance.Disturbance`), with the ``simulate`` path's controller and
checks.
"""

from __future__ import annotations

import concurrent.futures
import functools
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import ProblemError
from ..fileio import write_json, write_text
from ..forking import run_jobs
from ..result import PlanResult
from ..sim.plan import read_plan
from ..sim.run import check_simulable, import_mujoco
from ..sim.settings import SimulationSettings
from ..sweep.pools import worker_pool
from .draw import run_seeds
from .figures import DISTRIBUTION_FIGURE, SUCCESS_FIGURE, distribution_figure, success_figure
from .runs import RunTask, failed_record, play_run
from .spec import PerturbationSpec
from .store import RunStore
from .summary import CSV_FILE, JSON_FILE, csv_text, summarize, summary_columns


@dataclass(frozen=True)
class RobustnessResult:
    """A finished campaign: ``summary`` (:func:`~jumpopt.robust.summary.summarize`), every run's
    ``records`` in index order, the ``nominal`` run's record, the ``manifest`` (plan, spec, seed,
    settings), the store's ``folder`` and how many runs this call ``played`` (the rest were
    resumed from the folder)."""

    summary: dict[str, Any]
    records: list[dict[str, Any]]
    nominal: dict[str, Any]
    manifest: dict[str, Any]
    folder: Path
    played: int

    def to_data(self) -> dict[str, Any]:
        """The content of ``robustness.json``."""
        return {**self.summary, "plan": self.manifest["plan"], "seed": self.manifest["seed"],
                "spec": self.manifest["spec"], "settings": self.manifest["settings"],
                "jumpopt_version": __version__,
                "nominal": {key: self.nominal[key] for key in ("passed", "reason", "failed_checks")},
                "run_records": [{key: r[key] for key in ("index", "seed", "passed", "reason",
                                                         "failed_checks", "perturbation")}
                                for r in self.records]}

    def write(self, folder: str | Path, figures: bool = True) -> Path:
        """Write ``robustness.json``, ``robustness.csv`` and (``figures``) the two figures."""
        folder = Path(folder)
        write_text(folder / CSV_FILE, csv_text(self.records))
        if figures:       # each drawn whole on its own (forked, in a command's own process)
            plan = self.manifest["plan"]
            title = f"{plan['name'] or 'plan'} ({plan['method']}), φ = {plan['tilt']:.4g} rad"
            run_jobs([functools.partial(_write_figure, folder / SUCCESS_FIGURE, success_figure,
                                        self.records, title),
                      functools.partial(_write_figure, folder / DISTRIBUTION_FIGURE,
                                        distribution_figure, self.records, self.nominal, title)])
        write_json(folder / JSON_FILE, self.to_data())
        return folder


def _write_figure(path: Path, draw: Callable[..., Any], *arguments: Any) -> Path:
    """Draw the figure ``draw(*arguments)`` and write it to ``path`` (PNG, atomically)."""
    from ..plots import save_figure

    return save_figure(draw(*arguments), path, dpi=100)


def _plan_identity(plan: PlanResult, folder: str) -> dict[str, Any]:
    problem = plan.problem
    trajectory = hashlib.sha256(plan.trajectory.to_csv().encode()).hexdigest()
    return {"folder": folder, "name": problem.name, "method": plan.method,
            "tilt": problem.tilt, "phases": list(problem.phases), "problem_hash": problem.digest(),
            "trajectory_sha256": trajectory}


def _nominal(plan: PlanResult, settings: SimulationSettings) -> dict:
    """The unperturbed run (every spread 0, the problem's friction), judged alike."""
    still = PerturbationSpec(
        tilt_error={"sigma": 0.0}, mass={"sigma": 0.0}, com_offset={"sigma": 0.0},
        delay={"max": 0.0}, torque_noise={"sigma": 0.0}, posture_error={"sigma": 0.0},
        friction={"min": plan.problem.friction_coefficient, "max": plan.problem.friction_coefficient})
    return play_run(RunTask(plan, still, settings, -1, 0))


def _play(tasks: list[RunTask], store: RunStore, workers: int | None, scheduler: str | None,
          executor: str, progress: bool) -> None:
    """Play ``tasks`` on the pool, saving each record as it arrives (a killed campaign keeps them)."""
    if not tasks:
        return
    with worker_pool(executor, workers, scheduler) as pool:
        pending = {pool.submit(play_run, task): task for task in tasks}
        done = 0
        for future in concurrent.futures.as_completed(pending):
            task = pending[future]
            try:
                record = future.result()
            except Exception as exc:           # a worker that died: the run failed, with why
                record = failed_record(task, f"error: {type(exc).__name__}: {exc}")
            store.write(record)
            done += 1
            if progress:
                print(f"run {task.index}: {'pass' if record['passed'] else record['reason']} "
                      f"({done}/{len(tasks)})", flush=True)


def run_campaign(plan: PlanResult, runs: int, out: str | Path, *, source: str = "",
                 spec: PerturbationSpec | None = None, seed: int = 0, workers: int | None = None,
                 scheduler: str | None = None, executor: str = "process",
                 settings: SimulationSettings | None = None, progress: bool = False
                 ) -> RobustnessResult:
    """Play ``plan`` ``runs`` times under perturbations drawn from ``spec`` (default
    :class:`PerturbationSpec`) with campaign seed ``seed``, keeping one record per run in the store
    folder ``out`` (runs already there for the same campaign are resumed, not replayed).
    ``source`` names the plan's folder in the manifest. Writes no summary files: see
    :meth:`RobustnessResult.write`. Raises :class:`~jumpopt.errors.ProblemError` for bad ``runs``
    or ``seed``, a folder of another campaign, or a plan the simulation refuses."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ProblemError(f"runs: must be an integer ≥ 1 (the number of Monte-Carlo runs), got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ProblemError(f"seed: must be an integer ≥ 0, got {seed!r}")
    spec = spec or PerturbationSpec()
    settings = settings or SimulationSettings()
    check_simulable(plan)
    import_mujoco()
    out = Path(out)
    manifest = {"plan": _plan_identity(plan, source), "spec": spec.model_dump(mode="json"),
                "seed": seed, "settings": settings.model_dump(mode="json")}
    store = RunStore(out, manifest)
    seeds = run_seeds(seed, runs)
    todo = [RunTask(plan, spec, settings, i, s) for i, s in enumerate(seeds)
            if store.read(i, s) is None]
    _play(todo, store, workers, scheduler, executor, progress)
    records = [store.read(i, s) for i, s in enumerate(seeds)]
    missing = [i for i, r in enumerate(records) if r is None]
    if missing:
        raise ProblemError(f"{out}: runs {missing[:5]} were not written; run the command again "
                           "to resume")
    nominal = store.read_nominal()
    if nominal is None:
        nominal = _nominal(plan, settings)
        store.write_nominal(nominal)
    return RobustnessResult(summary=summarize(records), records=records, nominal=nominal,
                            manifest=manifest, folder=out, played=len(todo))


def run_robustness(result_folder: str | Path, runs: int, out: str | Path, *,
                   spec: PerturbationSpec | None = None, seed: int = 0,
                   workers: int | None = None, scheduler: str | None = None,
                   executor: str = "process", settings: SimulationSettings | None = None,
                   figures: bool = True, progress: bool = False) -> RobustnessResult:
    """Play the plan in ``result_folder`` ``runs`` times (:func:`run_campaign`, the store in
    ``out``) and write ``robustness.json``, ``robustness.csv`` and the figures to ``out``.

    Raises :class:`~jumpopt.errors.ResultError` when ``result_folder`` is not a plan's folder, and
    what :func:`run_campaign` raises."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ProblemError(f"runs: must be an integer ≥ 1 (the number of Monte-Carlo runs), got {runs!r}")
    folder = Path(result_folder)
    result = run_campaign(read_plan(folder), runs, out, source=str(folder), spec=spec, seed=seed,
                          workers=workers, scheduler=scheduler, executor=executor,
                          settings=settings, progress=progress)
    result.write(out, figures=figures)
    return result


def robustness_columns(plan: PlanResult, runs: int, seed: int = 0) -> dict[str, Any]:
    """The robustness columns of ``plan`` (:func:`~jumpopt.robust.summary.summary_columns`):
    ``runs`` runs under the default perturbations, played in this process (a sweep's worker),
    the store in a temporary folder."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="jumpopt-robustness-") as scratch:
        campaign = run_campaign(plan, runs, Path(scratch) / "store", seed=seed, executor="serial")
    return summary_columns(campaign.summary)
