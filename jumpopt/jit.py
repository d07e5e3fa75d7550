"""Compiled NLP evaluation, cached on disk.

The NLP is code-generated from its MX graph, in which each constraint group is one mapped function
over the knots, so the C source and its compile time do not grow with N. The shared library is
stored under the cache folder keyed by a hash of the generated source, so a machine compiles each
structure once; later runs load it. Without a C compiler, or when compiling fails, the caller gets
:class:`CompilerUnavailable` and falls back to the interpreted (expanded SX) evaluation.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca

#: Environment variable that overrides the cache folder.
CACHE_VARIABLE = "JUMPOPT_CACHE_DIR"
COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")


class CompilerUnavailable(RuntimeError):
    """No working C compiler: compiled evaluation is not possible here."""


def cache_folder() -> Path:
    """Where compiled NLPs are kept (``$JUMPOPT_CACHE_DIR`` or ``~/.cache/jumpopt/nlp``)."""
    configured = os.environ.get(CACHE_VARIABLE)
    return Path(configured) if configured else Path.home() / ".cache" / "jumpopt" / "nlp"


def compiler() -> str:
    """The C compiler to use; :class:`CompilerUnavailable` when there is none."""
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    raise CompilerUnavailable("no C compiler found (gcc, cc or clang): compiled evaluation is off")


def compiled_library(nlp_functions: ca.Function) -> Path:
    """Generate, compile (once per source) and return the shared library of ``nlp_functions``.

    ``nlp_functions`` is an (unexpanded) nlpsol whose dependencies are generated.
    """
    folder = cache_folder()
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        source_name = "jumpopt_nlp.c"
        cwd = os.getcwd()
        os.chdir(scratch)
        try:
            nlp_functions.generate_dependencies(source_name)
        finally:
            os.chdir(cwd)
        source = Path(scratch) / source_name
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:20]
        library = folder / f"nlp_{digest}.so"
        if library.is_file():
            return library
        partial = Path(scratch) / "partial.so"
        command = [compiler(), *COMPILE_FLAGS, str(source), "-o", str(partial), "-lm"]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise CompilerUnavailable(f"compiling the NLP failed: {done.stderr.strip()[:500]}")
        os.replace(partial, library)     # atomic: a concurrent run sees all or nothing
    return library


def compiled_solver(nlp, solver: str, options: dict[str, Any]) -> ca.Function:
    """An nlpsol whose function evaluations run compiled code (see the module docstring)."""
    template = ca.nlpsol("collocation_template", solver, nlp.nlp(), {**options, "expand": False})
    library = compiled_library(template)
    return ca.nlpsol("collocation", solver, str(library), options)
