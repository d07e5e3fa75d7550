"""The campaign's output folder: a manifest, and one record per run written as it finishes.

``DIR/robustness_manifest.json`` says what the runs are of (the plan, the spec, the seed, the
settings); ``DIR/runs/run_NNNNNN.json`` holds run NNNNNN's record and ``DIR/nominal.json`` the unperturbed
run's, each written atomically. A killed
campaign resumes: the records already written are kept, and only the missing runs are played. A
folder whose manifest describes another campaign is refused rather than mixed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import ProblemError
from ..fileio import write_json

MANIFEST_FILE = "robustness_manifest.json"
NOMINAL_FILE = "nominal.json"
RUNS_FOLDER = "runs"


class RunStore:
    """The records of the campaign described by ``manifest`` in ``folder`` (created if needed)."""

    def __init__(self, folder: str | Path, manifest: dict[str, Any]):
        self.folder = Path(folder)
        self.runs = self.folder / RUNS_FOLDER
        path = self.folder / MANIFEST_FILE
        if path.is_file():
            try:
                stored = json.loads(path.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                stored = None
            if stored != manifest:
                raise ProblemError(
                    f"{path}: this folder holds runs of another campaign (a different plan, "
                    "perturbation spec, seed or settings); choose another --out, or delete the "
                    "folder to start again")
        self.runs.mkdir(parents=True, exist_ok=True)
        if not path.is_file():
            write_json(path, manifest)

    def path(self, index: int) -> Path:
        return self.runs / f"run_{index:06d}.json"

    def read(self, index: int, seed: int) -> dict[str, Any] | None:
        """Run ``index``'s record, or None when it is missing, unreadable or of another seed."""
        record = _read(self.path(index))
        if record is None or record.get("index") != index or record.get("seed") != seed:
            return None
        return record

    def read_nominal(self) -> dict[str, Any] | None:
        """The unperturbed run's record, or None when it has not been saved."""
        return _read(self.folder / NOMINAL_FILE)

    def write_nominal(self, record: dict[str, Any]) -> None:
        write_json(self.folder / NOMINAL_FILE, record)

    def write(self, record: dict[str, Any]) -> None:
        """Save one run's record (atomically)."""
        write_json(self.path(int(record["index"])), record)


def _read(path: Path) -> dict[str, Any] | None:
    """The JSON mapping in ``path``, or None when it is missing or unreadable."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) else None
