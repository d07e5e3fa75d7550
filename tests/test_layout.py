"""The flat-vector layout: stage-wise interleaving, pack and unpack."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from jumpopt.layout import Layout


def test_blocks_interleave_stage_by_stage_in_spec_order():
    """Stage 0 holds q's first column then u's; stage 1 q, u and the junction block j; stage 2
    q's last column (u has one column fewer, j one column at stage 1)."""
    layout = Layout()
    layout.add("p", 2)                                     # a contiguous block first
    layout.add_stages([("q", 2, 3, 1.0), ("u", 1, 2, 10.0), ("j", 3, 1, 1.0, 1)])
    assert layout.blocks["q"].indices.tolist() == [[2, 5, 11], [3, 6, 12]]
    assert layout.blocks["u"].indices.tolist() == [[4, 7]]
    assert layout.blocks["j"].indices.tolist() == [[8], [9], [10]]
    assert layout.size == 13
    assert layout.blocks["u"].scale == 10.0


@st.composite
def stage_specs(draw):
    count = draw(st.integers(1, 5))
    return [(f"b{k}", draw(st.integers(1, 4)), draw(st.integers(0, 5)), 1.0,
             draw(st.integers(0, 4))) for k in range(count)]


def _reference_positions(specs, start):
    """The documented order, written as the loop it describes: stage by stage, and within a
    stage the blocks present there in the order of ``specs``."""
    positions = {name: np.empty((rows, columns), dtype=int) for name, rows, columns, _, _ in specs}
    size = start
    for stage in range(max(first + columns for _, _, columns, _, first in specs)):
        for name, rows, columns, _, first in specs:
            if first <= stage < first + columns:
                positions[name][:, stage - first] = size + np.arange(rows)
                size += rows
    return positions, size


@given(stage_specs(), st.integers(0, 7))
def test_stage_interleaving_is_the_documented_order_and_a_permutation(specs, start):
    layout = Layout()
    if start:
        layout.add("head", start)
    layout.add_stages(specs)
    expected, size = _reference_positions(specs, start)
    assert layout.size == size
    for name, indices in expected.items():
        assert layout.blocks[name].indices.shape == indices.shape
        assert np.array_equal(layout.blocks[name].indices, indices)
    every = np.concatenate([block.indices.ravel() for block in layout.blocks.values()])
    assert np.array_equal(np.sort(every), np.arange(layout.size))


def test_pack_and_unpack_are_inverse_with_the_scales():
    layout = Layout()
    layout.add_stages([("q", 2, 3, 2.0), ("u", 1, 2, 10.0)])
    values = {"q": np.arange(6.0).reshape(2, 3), "u": np.array([[5.0, -7.0]])}
    vector = layout.pack(values)
    assert vector[layout.blocks["u"].indices].tolist() == [[0.5, -0.7]]
    unpacked = layout.unpack(vector)
    assert np.allclose(unpacked["q"], values["q"]) and np.allclose(unpacked["u"], values["u"])
