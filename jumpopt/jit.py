"""Compiled NLP evaluation.

The NLP is code-generated from its MX graph, in which each constraint group is one mapped function
over the knots, so the C source and its compile time do not grow with N. The shared library is
stored by :mod:`jumpopt.solvercache` under the cache folder, keyed by the NLP's structure (not by
its generated code), so a machine generates and compiles each structure once and later runs load
the library without generating anything. Without a C compiler, or when compiling fails, the caller
gets :class:`CompilerUnavailable` and falls back to the interpreted (expanded SX) evaluation.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import casadi as ca

#: Environment variable that overrides the cache folder (see :func:`jumpopt.solvercache.cache_folder`).
CACHE_VARIABLE = "JUMPOPT_CACHE_DIR"
COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")


class CompilerUnavailable(RuntimeError):
    """No working C compiler: compiled evaluation is not possible here."""


def compiler() -> str:
    """The C compiler to use; :class:`CompilerUnavailable` when there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    raise CompilerUnavailable("no C compiler found (gcc, cc or clang): compiled evaluation is off")


def compile_library(template: Callable[[], ca.Function], scratch: Path) -> Path:
    """Generate and compile, in folder ``scratch``, the shared library of ``template()``.

    ``template`` builds an (unexpanded) nlpsol whose dependencies are generated; it is called
    only after a compiler was found. Returns the library's path inside ``scratch``.
    """
    command = [compiler(), *COMPILE_FLAGS]
    source_name = "jumpopt_nlp.c"
    cwd = os.getcwd()
    os.chdir(scratch)
    try:
        template().generate_dependencies(source_name)
    finally:
        os.chdir(cwd)
    library = scratch / "nlp.so"
    command += [str(scratch / source_name), "-o", str(library), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise CompilerUnavailable(f"compiling the NLP failed: {done.stderr.strip()[:500]}")
    return library
