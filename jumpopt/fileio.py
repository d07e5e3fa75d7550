"""Atomic output: a file or a folder is either its old content or its complete new content.

A file is written to a temporary file in the same folder, flushed to disk, then renamed over the
target (``os.replace`` is atomic on POSIX and Windows). A folder (:func:`atomic_folder`) is written
as a temporary sibling folder and swapped in when complete: the previous folder stays intact
until then, nothing of it survives in the new one, and of two writers to one folder the last to
finish wins whole. Temporary names start with :data:`TEMPORARY_PREFIX`, so that leftovers of an
interrupted write are recognised as jumpopt's own (:func:`is_leftover`) and removed. Every write
error is an :class:`~jumpopt.errors.OutputError` naming the file and what failed.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import errno
import functools
import io
import itertools
import json
import math
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from .errors import OutputError

encode_string = json.encoder.encode_basestring_ascii

#: Every temporary file or folder jumpopt writes starts with this (followed by the target's name).
TEMPORARY_PREFIX = ".jumpopt-tmp."


def is_leftover(path: Path) -> bool:
    """Whether ``path`` is a temporary file or folder of an interrupted jumpopt write."""
    return path.name.startswith(TEMPORARY_PREFIX)


def remove_leftovers(folder: Path) -> None:
    """Remove the leftovers of interrupted writes (:func:`is_leftover`) directly in ``folder``."""
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        for entry in folder.iterdir():
            if is_leftover(entry):
                _remove(entry)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def output_error(exc: OSError, action: str, path: str | Path | None = None,
                 replace: tuple[Path, Path] | None = None) -> OutputError:
    """An :class:`OutputError` naming the file of ``exc`` (else ``path``) and what failed;
    ``replace`` = (temporary, target) names the target instead of a temporary folder."""
    name = str(exc.filename if exc.filename is not None else path)
    if replace is not None:
        name = name.replace(str(replace[0]), str(replace[1]))
    return OutputError(f"{name}: cannot {action}: {exc.strerror or exc}")


@contextlib.contextmanager
def atomic_path(target: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success rename it to ``target``.

    ``suffix`` is the temporary file's extension (default: the target's), for writers such as
    matplotlib that pick the format from it. On an exception the temporary file is removed and
    ``target`` is left as it was.
    """
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f"{TEMPORARY_PREFIX}{target.name}.",
                                        suffix=suffix or target.suffix, dir=target.parent)
    except OSError as exc:
        raise OutputError(f"{target}: cannot create the file: {exc.strerror or exc}") from None
    os.close(handle)
    temporary = Path(name)
    try:
        os.chmod(temporary, 0o666 & ~_umask())      # mkstemp's 0600 would outlive the rename
        try:
            yield temporary
        except OSError as exc:
            raise output_error(exc, "write", target, replace=(temporary, target)) from None
        try:
            with open(temporary, "rb") as stream:
                os.fsync(stream.fileno())
            os.replace(temporary, target)
        except OSError as exc:
            raise output_error(exc, "write", target, replace=(temporary, target)) from None
    finally:
        if temporary.exists():
            temporary.unlink()


def rows_csv(rows: list[dict[str, Any]], cell: Any = str) -> str:
    """CSV text of flat rows: the header is the union of their keys in first-seen order, and
    ``cell`` turns each value (None for a missing key) into its text."""
    header = list(dict.fromkeys(key for row in rows for key in row))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([cell(row.get(key)) for key in header])
    return buffer.getvalue()


_UMASK_LOCK = threading.Lock()


def _umask() -> int:
    """The process's umask, read without changing it where the system shows it (Linux's
    ``/proc/self/status``): setting it to read it back would, for a moment, apply to files
    other threads create (a sweep writes its points from several threads)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    with _UMASK_LOCK:
        current = os.umask(0)
        os.umask(current)
        return current


def write_text(target: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``target`` atomically."""
    with atomic_path(target) as temporary:
        temporary.write_text(text, encoding="utf-8")


def write_new(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to the new file ``path`` in place and flush it to disk.

    Only for a file of a folder that is not visible yet (the temporary folder of
    :func:`atomic_folder`): the folder, swapped in whole, is what appears complete or not at all,
    so its files need no temporary names of their own. The flush to disk before the swap keeps
    the guarantee across a crash of the system: a folder in place holds its whole files.
    """
    with open(path, "x", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())


#: The magnitudes whose shortest round-trip text orjson writes as :func:`repr` does: decimal
#: notation in [1e-4, 1e16), zero of either sign, and exponent notation with a two- or
#: three-digit exponent below 1e-9. Elsewhere the two differ (orjson writes ``0.00001`` for
#: 1e-05 and ``1e-7`` for 1e-07; ``1e16`` or ``1e+16`` for 1e+16, by version; ``null``
#: for NaN), and repr formats the number.
_ORJSON_AS_REPR = (1e-4, 1e16, 1e-9)
#: Numbers of every kind :data:`_ORJSON_AS_REPR` trusts, checked once against repr
#: (:func:`_orjson_agrees`) before orjson formats anything.
_PROBES = (0.1, -1234.5678, 1e-4, 9999999999999998.0, 123456789.0, 0.0, -0.0, 1.5e-10,
           -2.2250738585072014e-308, 5e-324, 1e-300)
#: From this many numbers on, :func:`json_text` formats a list with :func:`number_texts` (each call
#: costs about 17 µs, repr about 1 µs a number).
ORJSON_FROM = 24


@functools.cache
def _orjson_agrees() -> bool:
    """Whether this orjson writes :data:`_PROBES` as repr does (else repr formats everything)."""
    return orjson.dumps(list(_PROBES)).decode() == "[" + ",".join(map(repr, _PROBES)) + "]"


def number_texts(values: Any) -> list[str]:
    """``repr`` of each number of ``values`` (a flat sequence of Python floats and ints, or a 1-D
    float64 array), character for character, about 8 times faster than :func:`repr`.

    repr's shortest round-trip digits are written by orjson (C code of the Ryū kind: 0.54 ms
    against 4.4 ms for 4,221 floats) wherever it formats them as repr does
    (:data:`_ORJSON_AS_REPR`), and by repr elsewhere; ``tests/test_files.py`` checks the two
    against each other on random doubles of every exponent. A sequence orjson cannot write (an
    int beyond 64 bits), and every sequence if this orjson formats :data:`_PROBES` otherwise, is
    written by repr alone.
    """
    try:
        if not _orjson_agrees():
            raise TypeError("orjson formats numbers otherwise")
        if isinstance(values, np.ndarray):
            array = np.ascontiguousarray(values, dtype=np.float64)
            text = orjson.dumps(array, option=orjson.OPT_SERIALIZE_NUMPY)
            exact: Any = None                    # the array's own floats, read where needed
        else:
            text, exact = orjson.dumps(values), values
            array = np.asarray(values, dtype=np.float64)
    except (TypeError, OverflowError):          # orjson.JSONEncodeError is a TypeError
        exact = values.astype(np.float64).tolist() if isinstance(values, np.ndarray) else values
        return [repr(value) for value in exact]
    if array.size == 0:
        return []
    texts = text.decode()[1:-1].split(",")
    magnitude = np.abs(array)
    low, high, tiny = _ORJSON_AS_REPR
    as_repr = ((magnitude >= low) & (magnitude < high)) | (magnitude < tiny)
    for index in np.flatnonzero(~as_repr).tolist():
        texts[index] = repr(float(array[index]) if exact is None else exact[index])
    return texts


def json_text(data: Any) -> str:
    """``data`` as the indented JSON text that :func:`write_json` writes (NaN as null).

    The text of ``json.dumps(data, indent=2, allow_nan=False)`` after numpy scalars are made
    Python numbers and non-finite floats None (:func:`_jsonable`), character for character, but
    written by :func:`_indented`: Python's encoder formats indented JSON one value at a time in
    Python, which made writing an optimizer's result (a few thousand numbers) take 25 ms.
    """
    parts: list[str] = []
    try:
        _indented(data, "\n", parts)
    except _Unusual:
        return json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n"
    return "".join(parts) + "\n"


def write_json(target: str | Path, data: Any) -> None:
    """Write ``data`` as indented JSON to ``target`` atomically (NaN is written as null)."""
    write_text(target, json_text(data))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):   # numpy scalars
        value = value.item()
    if isinstance(value, float) and value != value or value in (float("inf"), float("-inf")):
        return None
    return value


class _Unusual(Exception):
    """A value :func:`_indented` leaves to Python's encoder (which formats it or says why not)."""


_NUMBER_TYPES = ({float}, {int}, {int, float})
_CONSTANTS = {True: "true", False: "false", None: "null"}


def _indented(value: Any, newline: str, parts: list[str]) -> None:
    """Append the JSON text of ``_jsonable(value)``, indented by 2 from ``newline`` (a line break
    and the current indentation), to ``parts``; lists of plain numbers in one join."""
    kind = type(value)
    if kind is dict:
        if not value:
            parts.append("{}")
            return
        inner = newline + "  "
        parts.append("{")
        separator = inner
        for key, item in value.items():
            parts.append(separator)
            parts.append(encode_string(str(key)))
            parts.append(": ")
            _indented(item, inner, parts)
            separator = "," + inner
        parts.append(newline + "}")
    elif kind is list or kind is tuple:
        if not value:
            parts.append("[]")
            return
        inner = newline + "  "
        types = set(map(type, value))
        if types in _NUMBER_TYPES:
            texts = number_texts(value) if len(value) >= ORJSON_FROM else list(map(repr, value))
            if _finite(texts):
                parts.append(_number_list(texts, newline))
                return
        elif types <= {list, tuple} and _float_matrix(value, newline, parts):
            return
        parts.append("[")
        separator = inner
        for item in value:
            parts.append(separator)
            _indented(item, inner, parts)
            separator = "," + inner
        parts.append(newline + "]")
    elif kind is str:
        parts.append(encode_string(value))
    elif kind is float:
        parts.append(repr(value) if math.isfinite(value) else "null")
    elif kind is int:
        parts.append(repr(value))
    elif value is None or kind is bool:
        parts.append(_CONSTANTS[value])
    elif hasattr(value, "item") and callable(value.item):    # numpy scalars
        _indented(value.item(), newline, parts)
    else:
        raise _Unusual


def _finite(texts: list[str]) -> bool:
    return not ("nan" in texts or "inf" in texts or "-inf" in texts)


def _number_list(texts: list[str], newline: str) -> str:
    """The indented JSON text of a list of numbers, given their texts."""
    inner = newline + "  "
    return "[" + inner + ("," + inner).join(texts) + newline + "]"


def _float_matrix(rows: list | tuple, newline: str, parts: list[str]) -> bool:
    """Append the JSON text of ``rows``, equally long lists of finite floats (a stage's angles
    per knot), formatting all their numbers in one :func:`number_texts` call; False, appending
    nothing, for any other list or one of fewer than :data:`ORJSON_FROM` numbers."""
    width = len(rows[0])
    if width == 0 or width * len(rows) < ORJSON_FROM or any(len(row) != width for row in rows) \
            or set(map(type, itertools.chain.from_iterable(rows))) != {float}:
        return False
    texts = number_texts(np.array(rows, dtype=np.float64).ravel())
    if not _finite(texts):
        return False
    inner = newline + "  "
    parts.append("[")
    separator = inner
    for start in range(0, len(texts), width):
        parts.append(separator)
        parts.append(_number_list(texts[start:start + width], inner))
        separator = "," + inner
    parts.append(newline + "]")
    return True


# -- folders ------------------------------------------------------------------------------------
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(first: Path, second: Path) -> bool:
    """Swap two paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system or file system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second),
                 _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def _swap_in(temporary: Path, target: Path) -> None:
    """Put the complete folder ``temporary`` at ``target``; remove what was there."""
    try:
        os.rename(temporary, target)          # no folder there (or an empty one): one step
        return
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
    if _exchange(temporary, target):          # the old folder is now at ``temporary``
        _remove(temporary)
        return
    old = Path(tempfile.mkdtemp(prefix=f"{TEMPORARY_PREFIX}{target.name}.old.",
                                dir=target.parent))
    os.rename(target, old / target.name)      # a short moment without a folder at ``target``
    os.rename(temporary, target)
    _remove(old)


def _check_replaceable(target: Path, is_ours: Callable[[Path], bool], kind: str) -> None:
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise OutputError(f"{target}: exists and is not a folder; choose another --out")
    if not target.is_dir():
        return
    entries = [entry for entry in target.iterdir() if not is_leftover(entry)]
    if entries and not is_ours(target):
        raise OutputError(f"{target}: exists and holds files that are not a jumpopt {kind} "
                          f"(e.g. {entries[0].name!r}); choose another --out or empty it")


@contextlib.contextmanager
def atomic_folder(target: str | Path, is_ours: Callable[[Path], bool],
                  kind: str = "result", copy_from: Path | None = None) -> Iterator[Path]:
    """Yield a new temporary folder beside ``target``; when the block completes, it replaces
    ``target`` whole (see the module docstring).

    ``target`` may be absent, empty, or a folder that ``is_ours`` recognises as one jumpopt wrote
    (``kind`` names it in messages); anything else is refused before anything is written, so no
    folder of the user's is ever replaced. ``copy_from``: start from a copy of that folder's
    files (to add files to a result, as ``simulate`` does). On an exception the temporary folder
    is removed and ``target`` is left as it was; an :class:`OutputError` names the file.
    """
    target = Path(target)
    _check_replaceable(target, is_ours, kind)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_leftovers(target)
        temporary = Path(tempfile.mkdtemp(prefix=f"{TEMPORARY_PREFIX}{target.name}.",
                                          dir=target.parent))
    except OSError as exc:
        raise OutputError(f"{target}: cannot create the folder: {exc.strerror or exc}") from None
    try:
        try:
            os.chmod(temporary, 0o777 & ~_umask())
            if copy_from is not None:
                for entry in sorted(copy_from.iterdir()):
                    if entry.is_file() and not entry.is_symlink() and not is_leftover(entry):
                        shutil.copy2(entry, temporary / entry.name)
        except OSError as exc:
            raise output_error(exc, "write", target, replace=(temporary, target)) from None
        try:
            yield temporary
        except OutputError as exc:
            raise OutputError(str(exc).replace(str(temporary), str(target))) from None
        except OSError as exc:
            raise output_error(exc, "write", target, replace=(temporary, target)) from None
        try:
            _swap_in(temporary, target)
        except OSError as exc:
            raise output_error(exc, "replace the folder", target,
                               replace=(temporary, target)) from None
    finally:
        if temporary.exists():
            _remove(temporary)
