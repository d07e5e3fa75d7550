"""A CasADi SX function evaluated at many samples at once, as Python code of its instructions.

CasADi's ``Function.map(n)`` runs the function's SX instructions once per sample in its virtual
machine (about 15 ns an instruction here) after converting the arguments, and each call costs
about 0.2 ms of conversions whatever the count. :class:`Columns` translates the instruction list
once into a Python function, one line per instruction, and runs it

* on numpy vectors holding every sample (from :data:`NUMPY_FROM` samples on): about 1 µs an
  instruction whatever the count; at the 2002 instants of a dense verdict the model's
  evaluation (482 instructions before its subexpressions were folded, 379 since) took 2 ms
  instead of CasADi's map's 17 ms;
* on Python floats, one sample after the other, below that (the bisection steps of a threshold
  crossing, the single instants of a probe): about 60 ns an instruction; one sample of the
  model's evaluation takes 0.08 ms instead of 0.33 ms.

The numbers are CasADi's, bit for bit. The functions owning the formulas stay the CasADi
functions (:mod:`jumpopt.robot`); the translation replays their instructions in their order, each
the same IEEE double operation the virtual machine performs (sums, differences, products,
quotients, squares as x·x, negations, square roots; sines and cosines from the C library, as
CasADi's: Python's ``math`` and numpy call the same functions for doubles on this platform,
which ``tests/test_columns.py`` checks). A function with an operation outside :data:`_OPERATIONS`,
and a float evaluation that raises (a division by zero, the sine of an infinity, where CasADi
returns inf or nan), are evaluated by CasADi's own map.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

#: From this many samples on, the instructions run on numpy vectors of all the samples (about
#: 0.8 ms for the model's 482 instructions, whatever the count); below, on Python floats, one
#: sample after the other (about 30 µs each).
NUMPY_FROM = 24

#: The translation of each supported SX operation (``{0}``, ``{1}``: its arguments).
_OPERATIONS: dict[int, str] = {
    ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}", ca.OP_DIV: "{0} / {1}",
    ca.OP_NEG: "-{0}", ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "{0} + {0}", ca.OP_INV: "1.0 / {0}",
    ca.OP_SQRT: "sqrt({0})", ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})",
}
_VECTOR_NAMES = {"sqrt": np.sqrt, "sin": np.sin, "cos": np.cos, "inf": math.inf, "nan": math.nan}
_FLOAT_NAMES = {"sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "inf": math.inf,
                "nan": math.nan}


def _source(function: ca.Function) -> str | None:
    """Python source of ``evaluate(a0, …, out0, …)``: ``a<i>[k]`` is nonzero k of input i (a
    float or a vector of samples), ``out<j>[k]`` receives nonzero k of output j. None if an
    instruction has no translation."""
    inputs = ", ".join(f"a{i}" for i in range(function.n_in()))
    outputs = ", ".join(f"out{j}" for j in range(function.n_out()))
    lines = [f"def evaluate({inputs}, {outputs}):"]
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        args, results = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_CONST:
            lines.append(f"    w{results[0]} = {float(function.instruction_constant(k))!r}")
        elif op == ca.OP_INPUT:
            lines.append(f"    w{results[0]} = a{args[0]}[{args[1]}]")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    out{results[0]}[{results[1]}] = w{args[0]}")
        elif op in _OPERATIONS:
            expression = _OPERATIONS[op].format(*(f"w{a}" for a in args))
            lines.append(f"    w{results[0]} = {expression}")
        else:
            return None
    return "\n".join(lines) + "\n"


def _compiled(source: str, names: dict[str, Any], label: str) -> Callable[..., None]:
    namespace = dict(names)
    exec(compile(source, f"<jumpopt.columns {label}>", "exec"), namespace)   # noqa: S102
    return namespace["evaluate"]


class Columns:
    """``function`` (a CasADi Function of dense column-vector inputs) evaluated at many samples,
    each sample one column.

    Call it with one numpy array per input, of shape (size_i, n) (one column per sample), or a
    float shared by every sample (for a 1×1 input); it returns one array per output, of shape
    (rows·cols, n): each sample's output matrix flattened column-major (CasADi's order),
    structural zeros included. The values equal ``function.map(n)``'s bit for bit.
    """

    def __init__(self, function: ca.Function):
        for i in range(function.n_in()):
            sparsity = function.sparsity_in(i)
            if not (sparsity.is_dense() and sparsity.size2() == 1):
                raise ValueError(f"{function.name()}: input {i} is not a dense column vector")
        self.function = function
        self._outputs = [function.sparsity_out(i) for i in range(function.n_out())]
        self._sizes = [sparsity.nnz() for sparsity in self._outputs]
        self._dense_outputs = [sparsity.is_dense() for sparsity in self._outputs]
        source = _source(function) if function.is_a("SXFunction") else None
        self._vector = self._float = None
        if source is not None:
            self._vector = _compiled(source, _VECTOR_NAMES, function.name())
            self._float = _compiled(source, _FLOAT_NAMES, function.name())
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, *inputs: np.ndarray | float) -> list[np.ndarray]:
        vectors = [isinstance(x, np.ndarray) and x.ndim == 2 for x in inputs]
        count = max((x.shape[1] for x, v in zip(inputs, vectors, strict=True) if v), default=1)
        if self._vector is None:
            return self._mapped(count, inputs)
        if count >= NUMPY_FROM:
            nonzeros = self._vectors(count, inputs, vectors)
        else:
            try:
                nonzeros = self._floats(count, inputs, vectors)
            except (ArithmeticError, ValueError):    # CasADi gives inf or nan there: use it
                return self._mapped(count, inputs)
        return [values if dense else self._dense(sparsity, values) for sparsity, dense, values
                in zip(self._outputs, self._dense_outputs, nonzeros, strict=True)]

    def one(self, *inputs: list[float]) -> list[list[float]]:
        """One sample, in plain Python: each input as the list of its values, each output as the
        list of its values (flattened column-major, structural zeros included). The values of
        :meth:`__call__` at that sample, bit for bit, without the call's conversions to and from
        numpy: 9 µs instead of 30 µs for the heuristic's Newton function, whose steps at a single
        instant run on floats."""
        if self._float is not None:
            nonzeros = [[0.0] * size for size in self._sizes]
            try:
                self._float(*inputs, *nonzeros)
            except (ArithmeticError, ValueError):    # CasADi gives inf or nan there: use it
                pass
            else:
                return [values if dense else self._dense_list(sparsity, values)
                        for sparsity, dense, values
                        in zip(self._outputs, self._dense_outputs, nonzeros, strict=True)]
        columns = [np.asarray(x, dtype=float)[:, None] for x in inputs]
        return [column[:, 0].tolist() for column in self._mapped(1, tuple(columns))]

    @staticmethod
    def _dense_list(sparsity: ca.Sparsity, values: list[float]) -> list[float]:
        out = [0.0] * sparsity.numel()
        rows, cols = sparsity.get_triplet()
        for row, col, value in zip(rows, cols, values, strict=True):
            out[row + sparsity.size1() * col] = value
        return out

    def _vectors(self, count: int, inputs: tuple, vectors: list[bool]) -> list[np.ndarray]:
        arrays = [np.ascontiguousarray(x, dtype=float) if v else (float(x),)
                  for x, v in zip(inputs, vectors, strict=True)]
        nonzeros = [np.zeros((size, count)) for size in self._sizes]
        with np.errstate(all="ignore"):          # CasADi yields inf and nan silently, as here
            self._vector(*arrays, *nonzeros)
        return nonzeros

    def _floats(self, count: int, inputs: tuple, vectors: list[bool]) -> list[np.ndarray]:
        columns = [x.T.tolist() if v else [(float(x),)] * count
                   for x, v in zip(inputs, vectors, strict=True)]
        outputs = [[[0.0] * size for size in self._sizes] for _ in range(count)]
        for arguments, results in zip(zip(*columns, strict=True), outputs, strict=True):
            self._float(*arguments, *results)
        return [np.array([results[k] for results in outputs]).T for k in range(len(self._sizes))]

    @staticmethod
    def _dense(sparsity: ca.Sparsity, values: np.ndarray) -> np.ndarray:
        if sparsity.is_dense():
            return values
        out = np.zeros((sparsity.numel(), values.shape[1]))
        rows, cols = sparsity.get_triplet()
        out[np.asarray(rows) + sparsity.size1() * np.asarray(cols)] = values
        return out

    def _mapped(self, count: int, inputs: tuple) -> list[np.ndarray]:
        if count not in self._maps:
            self._maps[count] = self.function.map(count)
        results = self._maps[count](*inputs)
        results = results if isinstance(results, tuple) else (results,)
        out = []
        for sparsity, value in zip(self._outputs, results, strict=True):
            rows, cols = sparsity.size1(), sparsity.size2()
            block = np.asarray(value).reshape(rows, count, cols)      # [row, sample, col]
            out.append(block.transpose(2, 0, 1).reshape(rows * cols, count))
        return out
