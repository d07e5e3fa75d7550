"""Running a sweep: the orchestration over the specification and the modules that do the work.

:func:`run_sweep` runs the points (:mod:`jumpopt.sweep.runner`, in the pools of
:mod:`jumpopt.sweep.pools`: worker processes, a Dask cluster), saves each result as it finishes
and resumes a killed sweep (:mod:`jumpopt.sweep.store`), and writes ``sweep.csv``, the report and
the figures (:mod:`jumpopt.sweep.report`; the figures drawn on the workers, while the pool is still
up). Imports flow one way: spec ← store ← runner, report ← run.
"""

from __future__ import annotations

from concurrent.futures import Future
from pathlib import Path

from .pools import SCHEDULER_TIMEOUT, WorkerPool, check_scheduler
from .report import FIGURES, figure_png, write_figures, write_report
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
    finished: list[SweepResult] = []

    def finish(pool: WorkerPool) -> None:
        finished.append(_write_outputs(store, figures, pool))

    run_tasks(sweep, store, workers=workers, executor=executor, scheduler=scheduler,
              warm_start=warm_start, progress=progress, then=finish)
    return finished[0] if finished else _write_outputs(store, figures)


def _write_outputs(store: SweepStore, figures: bool, pool: WorkerPool | None = None
                   ) -> SweepResult:
    """Write ``sweep.csv``, ``report.md`` and (``figures``) the figures of every point ``store``
    holds; return that result. With the sweep's ``pool`` (still open, its workers idle), the
    workers draw the figures, each one (:func:`~jumpopt.sweep.report.figure_png`: the PNG comes
    back as bytes, this process writes it), while this process writes the table and the report;
    a figure whose worker fails is drawn here."""
    result = store.result()
    drawing = ({name: pool.submit(figure_png, result, name) for name in FIGURES}
               if figures and pool is not None else {})
    store.write_table(result)
    write_report(result, store.folder / "report.md")
    if figures:
        write_figures(result, store.folder / "figures",
                      render=lambda result, name: _drawn(drawing.get(name), result, name))
    return result


def _drawn(future: Future | None, result: SweepResult, name: str) -> bytes | None:
    """The PNG a worker drew (``future``), or drawn here when there is none or it failed."""
    if future is not None:
        try:
            return future.result()
        except Exception:       # noqa: BLE001 -- a dead pool, a worker without matplotlib
            pass
    return figure_png(result, name)
