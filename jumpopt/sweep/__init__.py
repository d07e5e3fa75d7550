"""Batch sweeps: one base problem, axes of field values, planner variants, results per point.

Modules, imported one way (no cycle):

* :mod:`~jumpopt.sweep.spec`: sweep files, their validation and expansion into points
  (:class:`Sweep`); imports nothing else of this package;
* :mod:`~jumpopt.sweep.store`: the resumable output folder, point records, ``sweep.csv``;
* :mod:`~jumpopt.sweep.pools`: where tasks run (worker processes, Dask, this process);
* :mod:`~jumpopt.sweep.runner`: continuation and the run loop;
* :mod:`~jumpopt.sweep.report`: figures and ``report.md``;
* :mod:`~jumpopt.sweep.run`: :func:`run_sweep`, the orchestration of the above.

The names below are imported when first used: :mod:`~jumpopt.sweep.pools` alone imports no
numerical library, so ``jumpopt sweep`` starts its worker processes before it imports the rest
(:func:`~jumpopt.sweep.pools.workers_started_ahead`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .run import run_sweep as run_sweep
    from .spec import Sweep as Sweep
    from .spec import is_angle_field as is_angle_field
    from .spec import load_sweep as load_sweep
    from .spec import sweep_from_data as sweep_from_data

#: Each public name and the module of this package that defines it.
_HOMES = {"run_sweep": "run", "Sweep": "spec", "is_angle_field": "spec", "load_sweep": "spec",
          "sweep_from_data": "spec"}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
