"""Helpers shared by the benchmark scripts (run them from the repository root): medians, the
machine, the in-process reference workload and the JSON of medians each benchmark writes."""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: Where each benchmark writes its JSON of medians by default: ``RESULTS / "<benchmark>.json"``.
RESULTS = REPO / "results" / "benchmarks"
#: What :func:`reference_solve` solves, as the benchmarks print it.
REFERENCE_SOLVE = "the reference solve"


def median_time(function: Callable[[], object], repeats: int) -> float:
    """Median wall time [s] of ``repeats`` calls of ``function``."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def machine() -> dict[str, object]:
    """The CPU, its cores, Python's version and the load average now."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:                     # no /proc (not Linux): the platform's name for it
        lines = []
    cpu = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")),
               platform.processor())
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "load_average": list(os.getloadavg())}


def reference_solve() -> Callable[[], object]:
    """The in-process benchmarks' reference workload, built once: a call solves the chained
    Rosenbrock problem (n = 20, from the classic start; 40 iterations, about 15 ms) with IPOPT
    through CasADi.

    It runs none of jumpopt's code, so its time moves with the machine and its load only; every
    in-process figure is printed as a ratio to its median measured in the same run. IPOPT's
    linear algebra is held to one thread, as jumpopt's solves are
    (:func:`jumpopt.blas.limit_solver_threads`)."""
    import casadi as ca

    from jumpopt.blas import limit_solver_threads

    limit_solver_threads()
    n = 20
    x = ca.SX.sym("x", n)
    objective = ca.sum1(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2)
    solver = ca.nlpsol("reference", "ipopt", {"x": x, "f": objective},
                       {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}})
    start = [-1.2 if k % 2 == 0 else 1.0 for k in range(n)]
    return lambda: solver(x0=start)


def ratio_line(name: str, seconds: float, reference: float, label: str, width: int = 46) -> str:
    """``name``'s median beside its ratio to the reference ``label``'s."""
    shown = f"{seconds * 1e3:9.2f} ms" if seconds < 1.0 else f"{seconds:9.3f} s "
    return f"  {name:<{width}} {shown}  {seconds / reference:7.2f}x {label}"


def write_medians(path: str | Path, benchmark: str, start: dict[str, object],
                  references: dict[str, float], rows: dict[str, dict[str, Any]],
                  **settings: Any) -> None:
    """Write a benchmark's medians to ``path`` as JSON: the machine (load average at the start
    and at the end), the run's settings, its references' medians [s] and each row (its median
    ``seconds``, the ``reference`` it is a ratio to, the ``ratio``, and what else it measured)."""
    data = _finite({"benchmark": benchmark,
                    "machine": {**start, "load_average_after": list(os.getloadavg())},
                    "settings": settings, "unit": "s (medians)", "references": references,
                    "rows": rows})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float (a figure that does not apply) made None."""
    if isinstance(value, dict):
        return {str(key): _finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def row(seconds: float, reference: str, references: dict[str, float], **extra: Any
        ) -> dict[str, Any]:
    """One row of :func:`write_medians`."""
    return {"seconds": seconds, "reference": reference,
            "ratio": seconds / references[reference], **extra}


def report(path: str | Path, benchmark: str, start: dict[str, object],
           figures: dict[str, tuple[float, str]], **settings: Any) -> None:
    """Print each of ``figures`` (name → (median [s], the reference it is a ratio to)) beside its
    ratio, and write them with :func:`write_medians`; a reference is the figure of that name."""
    references = {label: figures[label][0] for _, label in figures.values()}
    for name, (seconds, label) in figures.items():
        print(ratio_line(name, seconds, references[label], label))
    write_medians(path, benchmark, start, references,
                  {name: row(seconds, label, references) for name, (seconds, label) in
                   figures.items()}, **settings)
