"""The sampled trajectory of a plan and its CSV layout.

Arrays (n samples, SI, frame S0 of docs/model.md: x up, y horizontal, origin at the toe):

==================  =======  =====================================================================
field               shape    meaning
==================  =======  =====================================================================
``t``               (n,)     time from the start of the push-off [s]
``q``               (n, 3)   joint angles θ3 (ankle), θ4 (knee), θ5 (hip) [rad]
``qd``, ``qdd``     (n, 3)   joint rates [rad/s] and accelerations [rad/s²]
``tau``             (n, 3)   joint torques [N·m]
``com``             (n, 2)   whole-body CoM (x, y) [m]
``com_velocity``    (n, 2)   CoM velocity (x, y) [m/s]
``zmp_y``           (n,)     horizontal position of the ZMP / centre of pressure [m]
``momentum``        (n,)     angular momentum about the CoM [kg·m²/s]
``grf_normal``      (n,)     ground reaction normal to the tilted plane [N]
``grf_tangential``  (n,)     ground reaction along the plane, heel → toe positive [N]
``foot``            (n, 3)   optional: the toe's position (x, y) and the sole's absolute angle θ1
                             in S0 of the take-off foot (columns ``foot_x, foot_y, foot_angle``)
``phase``           (n,)     optional: the phase of each sample (``pushoff``, ``flight``,
                             ``landing``; last column)
==================  =======  =====================================================================

In flight the ZMP is undefined (NaN) and the ground reaction zero. A touchdown with a landing phase
appears twice: the flight's last sample (before the impact) and the landing's first (after it).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field

import numpy as np

from .errors import ResultError
from .fileio import number_texts
from .robot import JOINTS

#: Characters that make :mod:`csv`'s writer quote a field (its delimiter, quote and line breaks).
_CSV_SPECIAL = frozenset(',"\r\n')
#: Column order of ``trajectory.csv`` (phase, when present, is appended last).
CSV_COLUMNS: tuple[str, ...] = (
    "t",
    *(f"q_{j}" for j in JOINTS), *(f"qd_{j}" for j in JOINTS), *(f"qdd_{j}" for j in JOINTS),
    *(f"tau_{j}" for j in JOINTS),
    "com_x", "com_y", "com_vx", "com_vy", "zmp_y", "momentum", "grf_normal", "grf_tangential",
)
_JOINT_BLOCKS = {"q": "q", "qd": "qd", "qdd": "qdd", "tau": "tau"}
_VECTOR_BLOCKS = {"com": ("com_x", "com_y"), "com_velocity": ("com_vx", "com_vy")}
_SCALARS = ("zmp_y", "momentum", "grf_normal", "grf_tangential")
FOOT_COLUMNS = ("foot_x", "foot_y", "foot_angle")


@dataclass(frozen=True)
class Trajectory:
    """Sampled trajectory of a plan; see the module docstring for shapes and units."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp_y: np.ndarray
    momentum: np.ndarray
    grf_normal: np.ndarray
    grf_tangential: np.ndarray
    foot: np.ndarray | None = field(default=None)
    phase: tuple[str, ...] | None = field(default=None)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The trajectory as named 1-D columns in :data:`CSV_COLUMNS` order."""
        out: dict[str, np.ndarray] = {"t": self.t}
        for block in _JOINT_BLOCKS:
            array = getattr(self, block)
            for k, joint in enumerate(JOINTS):
                out[f"{block}_{joint}"] = array[:, k]
        for block, names in _VECTOR_BLOCKS.items():
            array = getattr(self, block)
            for k, name in enumerate(names):
                out[name] = array[:, k]
        for name in _SCALARS:
            out[name] = getattr(self, name)
        return {name: out[name] for name in CSV_COLUMNS}

    def select(self, phase: str) -> Trajectory:
        """The samples of one phase (all samples when the trajectory has no phases)."""
        if self.phase is None:
            return self
        keep = np.array([label == phase for label in self.phase])
        return Trajectory(**{name: (value[keep] if isinstance(value, np.ndarray) else
                                    (tuple(p for p, k in zip(value, keep, strict=True) if k)
                                     if value is not None else None))
                             for name, value in self.__dict__.items()})

    @classmethod
    def concatenate(cls, parts: list[Trajectory], phases: list[str]) -> Trajectory:
        """One trajectory from consecutive parts, each labelled with its phase."""
        fields = {}
        for name in ("t", "q", "qd", "qdd", "tau", "com", "com_velocity", "zmp_y", "momentum",
                     "grf_normal", "grf_tangential", "foot"):
            fields[name] = np.concatenate([getattr(part, name) for part in parts])
        fields["phase"] = tuple(label for part, label in zip(parts, phases, strict=True)
                                for _ in range(len(part)))
        return cls(**fields)

    def to_csv(self) -> str:
        """The CSV text of ``trajectory.csv`` (full float precision, ``repr`` round-trips).

        The text :mod:`csv`'s writer gives (``lineterminator="\\n"``), joined directly: no float's
        ``repr`` needs quoting, and a phase label that would is left to the writer."""
        columns = self.columns()
        header = (list(CSV_COLUMNS) + (list(FOOT_COLUMNS) if self.foot is not None else [])
                  + (["phase"] if self.phase is not None else []))
        blocks = [np.column_stack([columns[name] for name in CSV_COLUMNS])]
        if self.foot is not None:
            blocks.append(np.asarray(self.foot, dtype=float))
        numbers = np.hstack(blocks).astype(float)
        width = numbers.shape[1]
        texts = number_texts(numbers.ravel())               # repr's text: it round-trips
        rows = [texts[start:start + width] for start in range(0, len(texts), width)]
        if self.phase is not None and any(_CSV_SPECIAL & set(label) for label in set(self.phase)):
            buffer = io.StringIO()
            writer = csv.writer(buffer, lineterminator="\n")
            writer.writerow(header)
            writer.writerows([[*row, label] for row, label in zip(rows, self.phase, strict=True)])
            return buffer.getvalue()
        lines = [",".join(row) for row in rows]
        if self.phase is not None:
            lines = [f"{line},{label}" for line, label in zip(lines, self.phase, strict=True)]
        return "\n".join([",".join(header), *lines]) + "\n"

    @classmethod
    def from_csv(cls, text: str, source: str = "trajectory.csv") -> Trajectory:
        """Parse the text written by :meth:`to_csv`; raise :class:`ResultError` naming ``source``."""
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            raise ResultError(f"{source}: empty file")
        header = rows[0]
        expected = list(CSV_COLUMNS)
        has_phase = header[-1:] == ["phase"]
        has_foot = header[len(expected):len(expected) + 3] == list(FOOT_COLUMNS)
        if header[:len(expected)] != expected or \
                len(header) != len(expected) + 3 * has_foot + has_phase:
            raise ResultError(f"{source}: unexpected columns {header}; expected {expected} "
                              "(then optionally foot_x, foot_y, foot_angle and phase)")
        body = rows[1:]
        if len(body) < 2:
            raise ResultError(f"{source}: needs at least two samples, found {len(body)}")
        numeric = len(expected) + 3 * has_foot
        try:
            data = np.array([[float(v) for v in row[:numeric]] for row in body])
        except (ValueError, IndexError):
            raise ResultError(f"{source}: a row is incomplete or holds a non-number") from None
        if not np.all(np.isfinite(data[:, 0])):
            raise ResultError(f"{source}: the time column holds a non-finite value")
        col = {name: data[:, k] for k, name in enumerate(expected)}

        def joints(block: str) -> np.ndarray:
            return np.column_stack([col[f"{block}_{j}"] for j in JOINTS])

        return cls(
            t=col["t"], q=joints("q"), qd=joints("qd"), qdd=joints("qdd"), tau=joints("tau"),
            com=np.column_stack([col["com_x"], col["com_y"]]),
            com_velocity=np.column_stack([col["com_vx"], col["com_vy"]]),
            zmp_y=col["zmp_y"], momentum=col["momentum"], grf_normal=col["grf_normal"],
            grf_tangential=col["grf_tangential"],
            foot=data[:, len(expected):numeric] if has_foot else None,
            phase=tuple(row[-1] for row in body) if has_phase else None,
        )
