"""The threads of the dense linear algebra under IPOPT: one, unless the user chose otherwise.

IPOPT factorizes its KKT matrix with MUMPS, whose dense kernels call the OpenBLAS that CasADi
ships (``libcasadi-tp-openblas``). That OpenBLAS starts one thread per core, and on the KKT
systems of jumpopt its second thread waits for work by spinning: on the 2-core machine the whole
jump (a KKT system of about 6,000 rows) spent 0.8 s of system time in a 2.5 s process, and the
push-off at N = 1000 2.9 s for a 4.7 s solve, with the same wall time as one thread (N = 400:
2.24 and 2.02 s against 2.35 and 2.11 s). The spinning core is the one another sweep worker, or
another user's job, would run on. So :func:`limit_solver_threads` sets that OpenBLAS to one thread
before the first IPOPT solver is built, unless the environment sets ``OPENBLAS_NUM_THREADS``,
``GOTO_NUM_THREADS`` or ``OMP_NUM_THREADS`` (then OpenBLAS follows the user). numpy's own
OpenBLAS is left alone.
"""

from __future__ import annotations

import ctypes
import functools
import os
from pathlib import Path

import casadi as ca

#: Environment variables OpenBLAS reads its thread count from: when one is set, jumpopt leaves
#: the count to it.
USER_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
#: The file name pattern of the OpenBLAS in CasADi's package folder.
LIBRARY_PATTERN = "libcasadi-tp-openblas*"


@functools.cache
def limit_solver_threads() -> int | None:
    """Set CasADi's OpenBLAS to one thread (once per process); the count it then reports, or None
    where it was left alone: a :data:`USER_VARIABLES` entry is set, or this CasADi build's IPOPT
    loads no such library."""
    if any(os.environ.get(name) for name in USER_VARIABLES):
        return None
    library = ipopt_openblas()
    if library is None:
        return None
    library.openblas_set_num_threads(1)
    return int(library.openblas_get_num_threads())


def ipopt_openblas() -> ctypes.CDLL | None:
    """The OpenBLAS that CasADi's IPOPT plugin has loaded (the very copy MUMPS calls: it is looked
    up among the loaded libraries by name, never loaded anew), or None."""
    no_load = getattr(os, "RTLD_NOLOAD", None)
    if no_load is None:                            # a platform without dlopen's flags
        return None
    try:
        ca.load_nlpsol("ipopt")
    except RuntimeError:
        return None
    for path in sorted(Path(ca.__file__).parent.glob(LIBRARY_PATTERN)):
        try:
            library = ctypes.CDLL(path.name, mode=no_load | os.RTLD_LAZY)
        except OSError:                            # a file of another name than the loaded one
            continue
        if hasattr(library, "openblas_set_num_threads"):
            return library
    return None
