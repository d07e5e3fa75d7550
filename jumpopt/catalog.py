"""Built-in problems by name: ``paper:case01`` … ``paper:case10`` and the others that ship.

The problem files inside the package (``jumpopt/data/<group>/<name>.yaml``) are named
``<group>:<name>``; every command that takes a problem file takes such a name instead
(``jumpopt solve paper:case03 --out r``), so an installed jumpopt needs no checkout.
"""

from __future__ import annotations

import re
from pathlib import Path

from .errors import ProblemError

#: Where the built-in problems live, one folder per group.
DATA = Path(__file__).parent / "data"
#: The groups of built-in problems and what they hold.
GROUPS = {
    "paper": "the paper's ten cases (Table II), planned by its heuristic",
    "optimized": "the same ten cases planned by the optimizer (method: collocation)",
    "full_jump": "the paper's jump with its flight, flat and at ±10°",
}
_NAME = re.compile(r"^([a-z_]+):([A-Za-z0-9_]+)$")


def builtin_problems() -> dict[str, Path]:
    """Every built-in problem: its name → its file, sorted by name."""
    found = {f"{group}:{path.stem}": path for group in GROUPS
             for path in (DATA / group).glob("*.yaml")}
    return dict(sorted(found.items()))


def is_builtin_name(reference: str | Path) -> bool:
    """Whether ``reference`` is spelled like a built-in name (``group:name``), not a path."""
    return bool(_NAME.match(str(reference)))


def resolve_problem(reference: str | Path) -> Path:
    """The file of a problem reference: a built-in name (``paper:case01``) or a path."""
    if not is_builtin_name(reference) or Path(reference).exists():
        return Path(reference)
    reference = str(reference)
    known = builtin_problems()
    if str(reference) not in known:
        group = str(reference).split(":")[0]
        names = [n for n in known if n.startswith(f"{group}:")] or list(GROUPS)
        raise ProblemError(f"{reference}: no built-in problem of that name; `jumpopt list` shows "
                           f"them ({', '.join(names[:3])}, …), or give the path of a problem file")
    return known[str(reference)]


def description(path: Path) -> str:
    """The first comment line of a problem file (its one-line description)."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""
