"""jumpopt.columns: CasADi SX functions replayed as numpy vector operations, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from conftest import make_problem
from jumpopt.columns import NUMPY_FROM, Columns
from jumpopt.heuristic import HeuristicPlan, _reduced
from jumpopt.metrics import dense_instants


def _casadi(function: ca.Function, inputs, count: int) -> list[np.ndarray]:
    """The reference: CasADi's own map, each output flattened column-major per sample."""
    results = function.map(count)(*inputs)
    results = results if isinstance(results, tuple) else (results,)
    out = []
    for k, value in enumerate(results):
        rows, cols = function.size_out(k)
        dense = np.asarray(value).reshape(rows, count, cols)
        out.append(dense.transpose(2, 0, 1).reshape(rows * cols, count))
    return out


@pytest.mark.parametrize("count", [NUMPY_FROM, 2002])
def test_model_evaluation_is_casadis_bit_for_bit(model, count):
    rng = np.random.default_rng(count)
    q, qd, qdd = (rng.uniform(-3.0, 3.0, (3, count)) * scale for scale in (1.0, 10.0, 300.0))
    phi = 0.1234
    columns = Columns(model._evaluate)
    ours = columns(q, qd, qdd, phi)
    assert len(ours) == 1 and ours[0].shape == (model._evaluate.size1_out(0), count)
    assert np.array_equal(ours[0], _casadi(model._evaluate, (q, qd, qdd, phi), count)[0])
    few = columns(q[:, :3], qd[:, :3], qdd[:, :3], phi)       # below NUMPY_FROM: on floats
    assert np.array_equal(few[0], ours[0][:, :3])


@pytest.mark.parametrize("count", [3, NUMPY_FROM, 2001])
def test_floating_base_evaluation_is_its_functions_maps_bit_for_bit(model, count):
    rng = np.random.default_rng(count)
    Q, dQ, ddQ = (rng.uniform(-3.0, 3.0, (count, 6)) * scale for scale in (1.0, 10.0, 300.0))
    floating = model.floating
    ours = floating.evaluate(Q, dQ, ddQ)
    references = {"forces": floating.inverse_dynamics.map(count)(Q.T, dQ.T, ddQ.T),
                  "com": floating.com.map(count)(Q.T),
                  "com_velocity": floating.com_velocity.map(count)(Q.T, dQ.T),
                  "momentum": floating.momentum.map(count)(Q.T, dQ.T)}
    for name, reference in references.items():
        expected = np.asarray(reference).T
        expected = expected[:, 0] if name == "momentum" else expected
        assert ours[name].shape == expected.shape and np.array_equal(ours[name], expected), name


def test_inverse_kinematics_functions_are_casadis_bit_for_bit(model):
    """The heuristic's Newton step (residual and 2×2 Jacobian) and its rates, at the instants of
    a dense verdict on a tilted plane."""
    plan = HeuristicPlan.build(make_problem(tilt=0.15))
    t = dense_instants(np.linspace(0.0, plan.takeoff_time, 201))
    q, qd, qdd = plan.states(t)
    r, count = q[:, [0, 2]].T, len(t)
    kinematics = _reduced(plan.model)
    targets = np.vstack([plan.law.height(t), np.full(count, plan.com_y)])
    rates_in = (r, qd[:, [0, 2]].T, qdd[:, [0, 2]].T, plan.phi)
    for columns, inputs in ((kinematics.newton, (r, targets, plan.phi)),
                            (kinematics.rates, rates_in)):
        ours, reference = columns(*inputs), _casadi(columns.function, inputs, count)
        assert all(np.array_equal(a, b) for a, b in zip(ours, reference, strict=True))


@pytest.mark.parametrize("count", [5, 64])     # on floats, on vectors
def test_sparse_outputs_operations_without_translation_and_nonfinite_values(count):
    x, y = ca.SX.sym("x"), ca.SX.sym("y", 2)
    sparse = ca.SX(3, 2)
    sparse[0, 0], sparse[2, 1] = x * y[0], ca.sqrt(y[1]) / x    # 4 structural zeros
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(-1.0, 1.0, (1, count)), rng.uniform(0.1, 1.0, (2, count))
    xs[0, :3] = 0.0                                              # divisions by zero: inf, nan
    function = ca.Function("f", [x, y], [sparse, ca.vertcat(-y[0], ca.cos(x) ** 2)])
    ours = Columns(function)(xs, ys)
    assert ours[0].shape == (6, count) and not ours[0][[1, 2, 3, 4]].any()
    with np.errstate(all="ignore"):
        assert np.array_equal(ours[0][5], np.sqrt(ys[1]) / xs[0], equal_nan=True)
    finite = Columns(function)(xs[:, 3:], ys[:, 3:])           # no inf or nan on the way
    assert all(np.array_equal(a, b[:, 3:]) for a, b in zip(finite, ours, strict=True))
    assert all(np.array_equal(a, b, equal_nan=True)
               for a, b in zip(ours, _casadi(function, (xs, ys), count), strict=True))
    other = ca.Function("g", [x, y], [ca.atan2(y[0], x) + ca.tan(y[1])])   # no numpy form here
    assert np.array_equal(Columns(other)(xs, ys)[0], _casadi(other, (xs, ys), count)[0])


def test_one_sample_in_plain_python_is_the_call_bit_for_bit(model):
    """Columns.one (lists in, lists out) against the call on arrays: the model's evaluation, and
    a sparse output with a division by zero (CasADi's inf and nan, by its own map)."""
    rng = np.random.default_rng(7)
    q, qd, qdd = (rng.uniform(-3.0, 3.0, (3, 4)) * scale for scale in (1.0, 10.0, 300.0))
    columns = Columns(model._evaluate)
    whole = columns(q, qd, qdd, 0.1234)[0]
    for k in range(4):
        one = columns.one(q[:, k].tolist(), qd[:, k].tolist(), qdd[:, k].tolist(), [0.1234])
        assert len(one) == 1 and np.array_equal(np.array(one[0]), whole[:, k])
    x, y = ca.SX.sym("x"), ca.SX.sym("y", 2)
    sparse = ca.SX(3, 2)
    sparse[0, 0], sparse[2, 1] = x * y[0], ca.sqrt(y[1]) / x
    function = Columns(ca.Function("f", [x, y], [sparse, ca.vertcat(-y[0], x)]))
    for xs in (0.5, 0.0):                                       # 0: inf and nan, from CasADi
        one = function.one([xs], [0.3, 0.7])
        call = function(np.array([[xs]]), np.array([[0.3], [0.7]]))
        assert [len(v) for v in one] == [6, 2]
        assert all(np.array_equal(np.array(a), b[:, 0], equal_nan=True)
                   for a, b in zip(one, call, strict=True))


def test_matrix_inputs_are_refused():
    m = ca.SX.sym("m", 2, 2)
    with pytest.raises(ValueError, match="input 0 is not a dense column vector"):
        Columns(ca.Function("h", [m], [ca.trace(m)]))
