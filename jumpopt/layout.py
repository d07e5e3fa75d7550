"""The layout of a flat vector: named blocks, their shapes and scales, pack and unpack.

The optimizer's decision vector, its parameter vector and its constraint vector are each described
by one :class:`Layout`. Nobody else slices a flat vector by stride: code asks the layout for a
block by name (``layout.unpack(x)["q"]`` is a 3×N array) or for the meaning of one index
(``layout.locate(i)`` → ``("zmp_heel", 47, 0)``).

Blocks are ``rows``×``columns`` (a column per knot or interval). :meth:`Layout.add` appends a block
contiguously; :meth:`Layout.add_stages` interleaves several blocks column by column (stage-wise:
knot 0's q, q̇, τ, then knot 1's, …), the ordering structure-exploiting solvers need.

Decision variables are scaled: the vector the solver sees holds value/scale, so that every
variable is of order one (joint rates of ~10 rad/s and accelerations of ~100 rad/s² would
otherwise dominate the angles).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Block:
    """A named block; ``indices`` (rows, columns) are its entries' positions in the flat vector."""

    name: str
    indices: np.ndarray
    scale: float = 1.0

    @property
    def rows(self) -> int:
        return int(self.indices.shape[0])

    @property
    def columns(self) -> int:
        return int(self.indices.shape[1])


@dataclass
class Layout:
    """An ordered set of blocks making up one flat vector."""

    blocks: dict[str, Block] = field(default_factory=dict)
    size: int = 0

    def _register(self, name: str, indices: np.ndarray, scale: float) -> Block:
        if name in self.blocks:
            raise ValueError(f"block {name!r} is already in the layout")
        block = Block(name, indices, scale)
        self.blocks[name] = block
        return block

    def add(self, name: str, rows: int, columns: int = 1, scale: float = 1.0) -> Block:
        """Append a block of ``rows``×``columns`` entries, column by column."""
        indices = self.size + np.arange(rows * columns).reshape(columns, rows).T
        self.size += rows * columns
        return self._register(name, indices, scale)

    def add_stages(self, specs: list[tuple]) -> None:
        """Append blocks interleaved stage by stage (column by column).

        Each spec is ``(name, rows, columns, scale)`` or ``(name, rows, columns, scale, first)``:
        the block occupies stages ``first`` … ``first + columns − 1``; within a stage, blocks come
        in the order of ``specs``.
        """
        specs = [tuple(spec) + (0,) * (5 - len(spec)) for spec in specs]
        stages = max(first + columns for _, _, columns, _, first in specs)
        counts = np.zeros((stages, len(specs)), dtype=int)    # entries of each block per stage
        for j, (_, rows, columns, _, first) in enumerate(specs):
            counts[first:first + columns, j] = rows
        # where each block's entries start in each stage, stage after stage, blocks in spec order
        starts = (self.size + np.cumsum(counts.ravel()) - counts.ravel()).reshape(counts.shape)
        self.size += int(counts.sum())
        for j, (name, rows, columns, scale, first) in enumerate(specs):
            indices = starts[first:first + columns, j][None, :] + np.arange(rows)[:, None]
            self._register(name, indices, scale)

    def __contains__(self, name: str) -> bool:
        return name in self.blocks

    def symbolic(self, vector: ca.MX, scaled: bool = True) -> dict[str, ca.MX]:
        """Blocks of a symbolic flat vector, each rows×columns: in physical units, or as the
        solver sees them (``scaled=False``)."""
        out = {}
        for name, b in self.blocks.items():
            flat = vector[b.indices.T.ravel().tolist()]   # column by column
            block = ca.reshape(flat, b.rows, b.columns)
            out[name] = block * b.scale if scaled else block
        return out

    def unpack(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """Blocks of a numeric flat vector, in physical units, each of shape (rows, columns)."""
        vector = np.asarray(vector, dtype=float).ravel()
        return {name: vector[b.indices] * b.scale for name, b in self.blocks.items()}

    def pack(self, values: dict[str, np.ndarray], fill: float = 0.0) -> np.ndarray:
        """A flat vector (solver units) from physical block values; missing blocks get ``fill``."""
        vector = np.full(self.size, fill, dtype=float)
        for name, value in values.items():
            b = self.blocks[name]
            array = np.asarray(value, dtype=float)
            if array.ndim == 1 and array.size == b.rows * b.columns:
                array = array.reshape(b.columns, b.rows).T      # a flat block, column by column
            vector[b.indices] = np.broadcast_to(array, (b.rows, b.columns)) / b.scale
        return vector

    def locate(self, index: int) -> tuple[str, int, int]:
        """The block name, column (knot) and row of flat index ``index``."""
        for b in self.blocks.values():
            hit = np.argwhere(b.indices == index)
            if hit.size:
                row, column = hit[0]
                return b.name, int(column), int(row)
        raise IndexError(f"index {index} is outside the layout (size {self.size})")
