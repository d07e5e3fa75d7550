"""Running a sweep: the orchestration over the specification and the modules that do the work.

:func:`run_sweep` runs the points (:mod:`jumpopt.sweep.runner`, in the pools of
:mod:`jumpopt.sweep.pools`: worker processes, a Dask cluster), saves each result as it finishes
and resumes a killed sweep (:mod:`jumpopt.sweep.store`), and writes ``sweep.csv`` and the figures
(:mod:`jumpopt.sweep.report`). Imports flow one way: spec ← store ← runner, report ← run.
"""

from __future__ import annotations

from pathlib import Path

from .pools import SCHEDULER_TIMEOUT, check_scheduler
from .report import write_figures, write_report
from .runner import run_tasks
from .spec import Sweep, load_sweep
from .store import SweepResult, SweepStore


def run_sweep(sweep: Sweep | str | Path, out: str | Path, *, workers: int | None = None,
              executor: str = "process", scheduler: str | None = None, warm_start: bool = True,
              progress: bool = False, figures: bool = True,
              scheduler_timeout: float = SCHEDULER_TIMEOUT) -> SweepResult:
    """Run every point and variant of ``sweep`` and write the results to the folder ``out``.

    * ``executor``: ``process`` (a pool of ``workers`` spawned processes, default one per core),
      ``dask`` (a Dask cluster: the one at ``scheduler``, e.g. ``tcp://host:8786``, or a local one
      of ``workers`` processes) or ``serial`` (in this process, for debugging); a ``scheduler``
      that does not answer within ``scheduler_timeout`` seconds is refused before anything is
      written;
    * ``warm_start``: start each solve from the nearest finished point of its chain (continuation);
    * ``progress``: show a progress bar on stderr; ``figures``: write the figures (``report.md``
      and ``sweep.csv`` are always written).

    Finished points are saved as they arrive and skipped when the same sweep is run again into the
    same folder. Returns the :class:`~jumpopt.sweep.store.SweepResult` (all points, old and new).
    """
    if scheduler is not None:
        check_scheduler(scheduler, scheduler_timeout)
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    store = SweepStore.open(out, sweep)
    run_tasks(sweep, store, workers=workers, executor=executor, scheduler=scheduler,
              warm_start=warm_start, progress=progress)
    result = store.result()
    store.write_table(result)
    write_report(result, store.folder / "report.md")
    if figures:
        write_figures(result, store.folder / "figures")
    return result
