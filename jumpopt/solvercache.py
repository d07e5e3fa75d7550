"""NLP solvers built once per structure, kept in this process and on disk.

A solver is an ``nlpsol`` around one NLP (CasADi ``x``, ``p``, ``f``, ``g``) and one option set.
Its functions (the NLP, its gradient, constraint Jacobian and Lagrangian Hessian) are evaluated in
one of three ways, the *evaluation* (:data:`EVALUATIONS`):

* ``graph``: the NLP's MX graph as it is, each constraint group one mapped SX function over the
  knots, and its derivatives generated on that graph (maps of the point functions' derivatives).
  Building it costs little (0.1 s at N = 50, 0.9 s at N = 400), it is kept in this process only,
  and its evaluations cost about 3 to 4 times the expanded ones';
* ``expanded``: the NLP expanded to one SX graph, with its derivatives: the fastest to evaluate,
  but building it costs 0.45 s at N = 50 and 4.4 s at N = 400, and loading it from the disk cache
  about twice what building the graph costs (0.22 s at N = 50, 1.6 s at N = 400): worth it for a
  structure solved many times;
* ``compiled`` (``jit``): the graph's generated C code, compiled once per machine (:mod:`jumpopt.jit`).

For the expanded and the compiled evaluation :func:`solver` looks the solver up, in this order:

1. **this process**: the derivative functions of the NLP's structure, kept per entry key. IPOPT
   takes them as options (``grad_f``, ``jac_g``, ``hess_lag``), so the cold and the warm solver of
   one structure (different IPOPT options) share one set of derivative functions; FATROP takes no
   such options and keeps one whole solver per option set;
2. **the disk cache** (:func:`cache_folder`): an entry of the same key, written by an earlier
   process — CasADi's serialization of those functions (IPOPT), of the whole solver (FATROP), or
   the compiled library of the NLP (``jit``: see :mod:`jumpopt.jit`);
3. **building** it, then storing the entry.

The entry key is a SHA-256 over the caller's structure key (what the NLP depends on: stages, knots,
scheme, dynamics form, robot constants, objective terms), the solver, the evaluation (interpreted
or compiled), the CasADi version and a fingerprint of jumpopt's own source, so an entry is never
used by another CasADi, another jumpopt or another NLP. An entry is two files: ``KEY.json``, its
header (format, key, CasADi version, the payload's file name, length and SHA-256), and the payload
``KEY-SHA.casadi`` (or ``.so``). Both are written to a temporary file and moved into place with
:func:`os.replace`, so processes filling one entry at once leave one good entry. An entry whose
header or payload does not check out (truncated, other version, other key, unreadable), or whose
functions disagree with the NLP at a probe point, is rebuilt and overwritten, never used. The
folder keeps the :data:`MAX_ENTRIES` most recently used entries.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from . import __version__
from .blas import limit_solver_threads
from .jit import CACHE_VARIABLE, CompilerUnavailable, compile_library

#: Version of the entry layout; an entry of another layout is rebuilt.
ENTRY_FORMAT = 1
#: Options of every IPOPT solver built here: no gradient of the Lagrangian with respect to ``p`` (the
#: solver's ``lam_p`` output, which jumpopt does not use; at N = 50 it has 73,600 SX instructions,
#: the Hessian 112,982), the solution being otherwise bit for bit the same. FATROP needs it.
CHEAP_OPTIONS = {"no_nlp_grad": True, "calc_lam_p": False}
#: Entries kept in the cache folder: storing one more removes the least recently used.
MAX_ENTRIES = 24
#: The derivative functions IPOPT accepts as options, by option name and nlpsol function name.
_DERIVATIVES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}

#: The evaluations :func:`solver` offers (see the module docstring).
EVALUATIONS = ("graph", "expanded", "compiled")

_derivatives: dict[str, list[ca.Function]] = {}      # entry key -> [F, grad_f, jac_g, hess_lag]
_solvers: dict[str, ca.Function] = {}                # entry key (with options) -> whole solver
_source_digest: list[str] = []


def cache_folder() -> Path:
    """Where built solvers are kept: ``$JUMPOPT_CACHE_DIR``, else ``~/.cache/jumpopt/nlp``."""
    configured = os.environ.get(CACHE_VARIABLE)
    return Path(configured) if configured else Path.home() / ".cache" / "jumpopt" / "nlp"


def source_fingerprint() -> str:
    """SHA-256 (16 hex digits) of jumpopt's Python source, so edited code never loads an entry
    built by other code."""
    if not _source_digest:
        digest = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for path in sorted(root.rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode() + b"\0")
            digest.update(path.read_bytes() + b"\0")
        _source_digest.append(digest.hexdigest()[:16])
    return _source_digest[0]


def entry_key(structure: str, plugin: str, jit: bool) -> str:
    """The key of a cache entry (32 hex digits): see the module docstring."""
    parts = {"structure": structure, "solver": plugin, "jit": jit, "casadi": ca.__version__,
             "jumpopt": __version__, "source": source_fingerprint(), "format": ENTRY_FORMAT}
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def solver(structure: str, nlp: dict[str, ca.MX], plugin: str, options: dict[str, Any],
           structure_options: dict[str, Any] | None = None,
           evaluation: str = "expanded") -> ca.Function:
    """A ready ``nlpsol`` of ``nlp`` for ``plugin`` (``ipopt`` or ``fatrop``) and ``options``.

    ``structure`` is the caller's key of everything the NLP depends on (two NLPs of one key must
    be the same NLP); ``structure_options`` are solver options that follow from the NLP itself
    (FATROP's ``structure_detection`` and ``equality``) and take part in the entry;
    ``evaluation`` is one of :data:`EVALUATIONS` (``compiled`` falls back, with a warning, to
    ``expanded`` when no C compiler works: :func:`solver_and_evaluation` says which was used).
    """
    return solver_and_evaluation(structure, nlp, plugin, options, structure_options,
                                 evaluation)[0]


def solver_and_evaluation(structure: str, nlp: dict[str, ca.MX], plugin: str,
                          options: dict[str, Any], structure_options: dict[str, Any] | None = None,
                          evaluation: str = "expanded") -> tuple[ca.Function, str]:
    """:func:`solver` and the evaluation it uses: ``evaluation``, or ``expanded`` where a
    ``compiled`` one fell back."""
    if evaluation not in EVALUATIONS:
        raise ValueError(f"evaluation {evaluation!r} is not one of {EVALUATIONS}")
    structure_options = structure_options or {}
    if plugin == "ipopt":
        limit_solver_threads()                 # before IPOPT's linear algebra first runs
        options = {**options, **CHEAP_OPTIONS}
    if evaluation == "compiled":
        try:
            return _compiled(structure, nlp, plugin, {**options, **structure_options}), evaluation
        except CompilerUnavailable as exc:
            warnings.warn(f"{exc}; using interpreted evaluation", stacklevel=4)
    if evaluation == "graph":
        return _graph_solver(structure, nlp, plugin, options, structure_options), evaluation
    if plugin == "ipopt" and not structure_options:
        functions = _ipopt_functions(entry_key(structure, plugin, False), nlp, options)
        return _sharing_solver(functions, options), "expanded"
    return _whole_solver(structure, nlp, plugin, {**options, **structure_options}), "expanded"


def functions(structure: str, names: tuple[str, ...],
              build: Callable[[], dict[str, ca.Function]]) -> dict[str, ca.Function]:
    """The CasADi functions ``build`` makes (by name, exactly ``names``), loaded from the disk
    cache when an entry of the key ``structure`` holds them, else built and stored.

    For functions that cost more to build than to load and that need no check against an NLP
    (the robot model's: ``structure`` must then name everything they depend on). Their entries
    are kept in the subfolder ``functions`` of :func:`cache_folder`, apart from the solvers'."""
    key = entry_key(structure + "|" + ",".join(names), "functions", False)
    folder = cache_folder() / "functions"
    loaded = _load_functions(folder, key)
    if loaded is not None and len(loaded) == len(names):
        return dict(zip(names, loaded, strict=True))
    built = build()
    _store_functions(folder, key, [built[name] for name in names])
    return built


def clear_memory() -> None:
    """Forget the solvers kept in this process (the disk cache stays)."""
    _derivatives.clear()
    _solvers.clear()


# -- the three kinds of entry ---------------------------------------------------------------------
def _ipopt_functions(key: str, nlp: dict[str, ca.MX], options: dict[str, Any]) -> list[ca.Function]:
    """[F: (x, p) -> (f, g) in SX, grad_f, jac_g, hess_lag] of ``nlp``, from memory, disk or built."""
    if key in _derivatives:
        return _derivatives[key]
    folder = cache_folder()
    functions = _load_functions(folder, key)
    if functions is not None and not _agrees(nlp, lambda: functions[0]):
        functions = None
    if functions is None:
        functions = build_functions(nlp, options)
        _store_functions(folder, key, functions)
    _derivatives[key] = functions
    return functions


def _graph_solver(structure: str, nlp: dict[str, ca.MX], plugin: str, options: dict[str, Any],
                  structure_options: dict[str, Any]) -> ca.Function:
    """An nlpsol evaluating ``nlp``'s MX graph; IPOPT's solvers of one structure share one set of
    derivative functions, built in this process (never stored: building them costs about what
    loading them would)."""
    if plugin != "ipopt" or structure_options:
        return ca.nlpsol("collocation", plugin, nlp, {**options, **structure_options,
                                                      "expand": False})
    key = "graph|" + entry_key(structure, plugin, False)
    if key not in _derivatives:
        nlp_function = _nlp_function(nlp)
        built = ca.nlpsol("collocation", "ipopt", nlp_function, {**options, "expand": False})
        _derivatives[key] = [nlp_function,
                             *(built.get_function(name) for name in _DERIVATIVES.values())]
    return _sharing_solver(_derivatives[key], options)


def _sharing_solver(functions: list[ca.Function], options: dict[str, Any]) -> ca.Function:
    """An IPOPT nlpsol of ``functions`` = [F: (x, p) -> (f, g), grad_f, jac_g, hess_lag] that
    evaluates the given derivatives instead of generating its own (so solvers share them)."""
    nlp_function, *derivatives = functions
    shared = dict(zip(_DERIVATIVES, derivatives, strict=True))
    return ca.nlpsol("collocation", "ipopt", nlp_function, {**options, **shared})


def build_functions(nlp: dict[str, ca.MX], options: dict[str, Any]) -> list[ca.Function]:
    """Expand ``nlp`` to SX and generate its derivatives: [F: (x, p) -> (f, g), grad_f, jac_g,
    hess_lag] (the slow step that the caches avoid)."""
    nlp_function = _nlp_function(nlp).expand()
    built = ca.nlpsol("collocation", "ipopt", nlp_function, options)
    return [nlp_function, *(built.get_function(name) for name in _DERIVATIVES.values())]


def _whole_solver(structure: str, nlp: dict[str, ca.MX], plugin: str,
                  options: dict[str, Any]) -> ca.Function:
    """A whole serialized solver per option set (FATROP takes no derivative functions)."""
    options = {**options, "expand": True}
    key = entry_key(structure + "|" + repr(sorted(options.items())), plugin, False)
    if key not in _solvers:
        folder = cache_folder()
        loaded = _load_functions(folder, key)
        if loaded is not None and _agrees(nlp, lambda: _nlp_of(loaded[0])):
            _solvers[key] = loaded[0]
        else:
            _solvers[key] = ca.nlpsol("collocation", plugin, nlp, options)
            _store_functions(folder, key, [_solvers[key]])
    return _solvers[key]


def _compiled(structure: str, nlp: dict[str, ca.MX], plugin: str,
              options: dict[str, Any]) -> ca.Function:
    """An nlpsol evaluating the compiled library of ``nlp`` (compiled once per entry key)."""
    key = entry_key(structure, plugin, True)
    folder = cache_folder()
    library = _entry_payload(folder, key, ".so")
    if library is not None and not _agrees(nlp, lambda: ca.external("nlp_g", str(library)),
                                           compiled=True):
        library = None
    if library is None:
        def template() -> ca.Function:
            return ca.nlpsol("collocation_template", plugin, nlp, {**options, "expand": False})
        try:
            with tempfile.TemporaryDirectory(dir=_ensure(folder)) as scratch:
                built = compile_library(template, Path(scratch))
                library = _store_payload(folder, key, built, ".so")
        except OSError as exc:           # the library must live in the cache to be loaded
            raise CompilerUnavailable(f"solver cache {folder} is not writable ({exc})") from exc
    return ca.nlpsol("collocation", plugin, str(library), options)


# -- checks ---------------------------------------------------------------------------------------
def _nlp_function(nlp: dict[str, ca.MX]) -> ca.Function:
    return ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])


def _nlp_of(solver_function: ca.Function) -> ca.Function:
    """(x, p) -> (f, g) of a (loaded) nlpsol."""
    f, g = solver_function.get_function("nlp_f"), solver_function.get_function("nlp_g")
    x, p = ca.MX.sym("x", f.sparsity_in(0)), ca.MX.sym("p", f.sparsity_in(1))
    return ca.Function("nlp", [x, p], [f(x, p), g(x, p)], ["x", "p"], ["f", "g"])


def _agrees(nlp: dict[str, ca.MX], function: Callable[[], ca.Function],
            compiled: bool = False) -> bool:
    """Whether a loaded (x, p) -> (f, g) (or g alone, ``compiled``) is ``nlp``'s at a probe point;
    False also when the loaded entry cannot be opened or evaluated."""
    try:
        return _agrees_at_probe(nlp, function(), compiled)
    except RuntimeError:                      # CasADi's errors: a library that does not load, ...
        return False


def _agrees_at_probe(nlp: dict[str, ca.MX], loaded: ca.Function, compiled: bool) -> bool:
    reference = _nlp_function(nlp)
    sizes = [reference.sparsity_in(i).shape for i in range(2)]
    if [loaded.sparsity_in(i).shape for i in range(min(loaded.n_in(), 2))] != sizes:
        return False
    point = [ca.DM(_probe(shape[0])) for shape in sizes]
    expected = [np.asarray(value).ravel() for value in reference.call(point)]
    got = [np.asarray(value).ravel() for value in loaded.call(point)]
    if compiled:
        expected = expected[1:]
    return len(got) == len(expected) and all(
        a.shape == b.shape and np.allclose(a, b, rtol=1e-8, atol=1e-10, equal_nan=True)
        for a, b in zip(expected, got, strict=True))


def _probe(size: int) -> np.ndarray:
    """A fixed, irregular point in [0.2, 0.8)^size (the golden-ratio sequence; no numpy.random,
    whose import costs a process that plans once 10 ms)."""
    return 0.2 + 0.6 * np.modf(np.arange(1, size + 1) * 0.6180339887498949)[0]


# -- entries on disk ------------------------------------------------------------------------------
def _ensure(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _entry_payload(folder: Path, key: str, suffix: str) -> Path | None:
    """The payload file of entry ``key`` if its header and payload check out, else None."""
    try:
        header = json.loads((folder / f"{key}.json").read_text(encoding="utf-8"))
        if not isinstance(header, dict):
            return None
        payload = folder / str(header["payload"])
        valid = (header.get("format") == ENTRY_FORMAT and header.get("key") == key
                 and header.get("casadi") == ca.__version__ and payload.suffix == suffix
                 and payload.parent == folder and payload.stat().st_size == header["length"]
                 and _sha256(payload) == header["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not valid:
        return None
    try:
        os.utime(folder / f"{key}.json")      # marks the entry as used (see :func:`_evict`)
    except OSError:
        pass
    return payload


def _load_functions(folder: Path, key: str) -> list[ca.Function] | None:
    payload = _entry_payload(folder, key, ".casadi")
    if payload is None:
        return None
    try:
        loaded = ca.FileDeserializer(str(payload)).unpack()
    except RuntimeError:
        return None
    functions = loaded if isinstance(loaded, list) else [loaded]
    if not all(isinstance(item, ca.Function) for item in functions):
        return None
    return functions


def _store_functions(folder: Path, key: str, functions: list[ca.Function]) -> None:
    """Serialize ``functions`` as entry ``key`` (best effort: an unwritable cache is skipped)."""
    try:
        with tempfile.TemporaryDirectory(dir=_ensure(folder)) as scratch:
            path = Path(scratch) / "payload.casadi"
            serializer = ca.FileSerializer(str(path))
            serializer.pack(functions)
            del serializer                                  # flushes and closes the file
            _store_payload(folder, key, path, ".casadi")
    except OSError as exc:
        warnings.warn(f"solver cache {folder} is not writable ({exc}); not stored", stacklevel=4)


def _store_payload(folder: Path, key: str, built: Path, suffix: str) -> Path:
    """Move ``built`` into place as entry ``key``'s payload, then write its header (atomically)."""
    sha = _sha256(built)
    payload = folder / f"{key}-{sha[:16]}{suffix}"
    os.replace(built, payload)
    header = {"format": ENTRY_FORMAT, "key": key, "casadi": ca.__version__,
              "jumpopt": __version__, "payload": payload.name,
              "length": payload.stat().st_size, "sha256": sha}
    _atomic_write(folder / f"{key}.json", json.dumps(header, indent=1))
    _evict(folder)
    return payload


def _evict(folder: Path) -> None:
    """Remove all but the :data:`MAX_ENTRIES` most recently used entries, and payloads no header names
    that are over an hour old (left by a process that stopped between its two writes)."""
    headers = sorted(folder.glob("*.json"), key=_mtime, reverse=True)
    named = set()
    for rank, header in enumerate(headers):
        try:
            payload = str(json.loads(header.read_text(encoding="utf-8"))["payload"])
        except (OSError, ValueError, KeyError, TypeError):
            payload = ""
        if rank < MAX_ENTRIES:
            named.add(payload)
            continue
        header.unlink(missing_ok=True)
        if payload:
            (folder / payload).unlink(missing_ok=True)
    for path in [*folder.glob("*.casadi"), *folder.glob("*.so")]:
        if path.name not in named and _mtime(path) < time.time() - 3600:
            path.unlink(missing_ok=True)


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:                             # removed meanwhile by another process
        return 0.0


def _atomic_write(path: Path, text: str) -> None:
    handle, partial = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(handle, "w", encoding="utf-8") as stream:
        stream.write(text)
    os.chmod(partial, 0o644)
    os.replace(partial, path)
