"""Batch sweeps: one base problem, axes of field values, planner variants, results per point.

Modules, imported one way (no cycle):

* :mod:`~jumpopt.sweep.spec`: sweep files, their validation and expansion into points
  (:class:`Sweep`); imports nothing else of this package;
* :mod:`~jumpopt.sweep.store`: the resumable output folder, point records, ``sweep.csv``;
* :mod:`~jumpopt.sweep.pools`: where tasks run (spawned processes, Dask, this process);
* :mod:`~jumpopt.sweep.runner`: continuation and the run loop;
* :mod:`~jumpopt.sweep.report`: figures and ``report.md``;
* :mod:`~jumpopt.sweep.run`: :func:`run_sweep`, the orchestration of the above.
"""

from .run import run_sweep
from .spec import Sweep, is_angle_field, load_sweep, sweep_from_data

__all__ = ["Sweep", "is_angle_field", "load_sweep", "run_sweep", "sweep_from_data"]
