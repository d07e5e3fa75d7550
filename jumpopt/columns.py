"""A CasADi SX function evaluated at many samples at once: numpy's vector operations.

CasADi's ``Function.map(n)`` runs the function's SX instructions once per sample in its virtual
machine (about 15 ns an instruction here, plus converting the arguments and results). Evaluating
each instruction once for all samples as a numpy operation on a vector of them costs about 1 µs
an instruction, whatever the count: at the 2002 instants of a dense verdict, the model's
482-instruction evaluation takes 2.3 ms instead of 17 ms, the heuristic's inverse-kinematics step
0.7 ms instead of 4.6 ms.

The numbers are the same, bit for bit. The functions owning the formulas stay the CasADi
functions (:mod:`jumpopt.robot`); this module only replays their instructions in order, each
operation being the same IEEE double operation the virtual machine performs (sums, products,
quotients, squares, negations, square roots; sines and cosines from the C library's ``sin``/``cos``,
as CasADi's: numpy calls the same functions for float64 on this platform, which
``tests/test_columns.py`` checks). A function using an operation outside :data:`_UNARY` and
:data:`_BINARY`, and a call with fewer than :data:`NUMPY_FROM` samples (where CasADi's call is
cheaper than a numpy operation per instruction), are evaluated by CasADi's own map.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

#: From this many samples on, the instructions run as numpy vector operations; below, as one
#: call of CasADi's map (cheaper for a handful of samples: 0.2 ms against 0.7 ms for one sample
#: of the model's evaluation; 2 ms against 0.9 ms at 201 samples).
NUMPY_FROM = 32

_UNARY: dict[int, Callable[[np.ndarray], np.ndarray]] = {
    ca.OP_NEG: np.negative, ca.OP_SQ: np.square, ca.OP_SQRT: np.sqrt, ca.OP_SIN: np.sin,
    ca.OP_COS: np.cos, ca.OP_TWICE: lambda x: x + x, ca.OP_INV: lambda x: 1.0 / x,
}
_BINARY: dict[int, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ca.OP_ADD: np.add, ca.OP_SUB: np.subtract, ca.OP_MUL: np.multiply, ca.OP_DIV: np.divide,
}
# Steps of the compiled program (first entry of each tuple).
_CONSTANT, _INPUT, _OUTPUT, _UNARY_STEP, _BINARY_STEP = range(5)


def _program(function: ca.Function) -> list[tuple] | None:
    """The instructions of an SX ``function`` as steps over a work list, or None if one of them
    has no numpy counterpart here."""
    steps: list[tuple] = []
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        args, results = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_CONST:
            steps.append((_CONSTANT, results[0], float(function.instruction_constant(k))))
        elif op == ca.OP_INPUT:
            steps.append((_INPUT, results[0], args[0], args[1]))
        elif op == ca.OP_OUTPUT:
            steps.append((_OUTPUT, args[0], results[0], results[1]))
        elif op in _UNARY:
            steps.append((_UNARY_STEP, results[0], _UNARY[op], args[0]))
        elif op in _BINARY:
            steps.append((_BINARY_STEP, results[0], _BINARY[op], args[0], args[1]))
        else:
            return None
    return steps


class Columns:
    """``function`` (a CasADi Function of dense column-vector or scalar inputs) evaluated at many
    samples, each sample one column.

    Call it with one array per input, of shape (size_i, n) (one column per sample) or a scalar
    shared by every sample (a float, for a 1×1 input); it returns one array per output, of shape
    (rows·cols, n): each sample's output matrix flattened column-major (CasADi's order), structural
    zeros included. The values equal ``function.map(n)``'s bit for bit.
    """

    def __init__(self, function: ca.Function):
        for i in range(function.n_in()):
            sparsity = function.sparsity_in(i)
            if not (sparsity.is_dense() and sparsity.size2() == 1):
                raise ValueError(f"{function.name()}: input {i} is not a dense column vector")
        self.function = function
        self._outputs = [function.sparsity_out(i) for i in range(function.n_out())]
        self._program = _program(function) if function.is_a("SXFunction") else None
        self._work = function.sz_w()
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, *inputs: np.ndarray | float) -> list[np.ndarray]:
        count = max((np.shape(x)[1] for x in inputs if np.ndim(x) == 2), default=1)
        if self._program is None or count < NUMPY_FROM:
            return self._mapped(count, inputs)
        arrays = [np.ascontiguousarray(x, dtype=float) if np.ndim(x) == 2 else float(x)
                  for x in inputs]
        work: list = [None] * self._work
        nonzeros = [np.zeros((s.nnz(), count)) for s in self._outputs]
        with np.errstate(all="ignore"):          # CasADi yields inf and nan silently, as here
            for step in self._program:
                kind = step[0]
                if kind == _BINARY_STEP:
                    work[step[1]] = step[2](work[step[3]], work[step[4]])
                elif kind == _UNARY_STEP:
                    work[step[1]] = step[2](work[step[3]])
                elif kind == _CONSTANT:
                    work[step[1]] = step[2]
                elif kind == _INPUT:
                    value = arrays[step[2]]
                    work[step[1]] = value[step[3]] if isinstance(value, np.ndarray) else value
                else:
                    nonzeros[step[2]][step[3]] = work[step[1]]
        return [self._dense(s, values) for s, values in zip(self._outputs, nonzeros, strict=True)]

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
