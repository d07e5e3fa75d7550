"""Parsing of angles written in problem and robot files.

An angle is a number in radians, or a string: an arithmetic expression in numbers and ``pi``
(``"pi/18"``, ``"-pi/36"``, ``"2*pi/3"``), optionally followed by a unit ``rad``, ``deg`` or ``°``
(``"10 deg"``, ``"-5°"``, ``"0.1 rad"``). Strings are parsed with :mod:`ast` against a whitelist of
node types; nothing is evaluated by ``eval``.
"""

from __future__ import annotations

import ast
import math
import operator
import re

_UNIT_SCALE = {"rad": 1.0, "deg": math.pi / 180.0, "°": math.pi / 180.0}
_UNIT_RE = re.compile(r"^(?P<expr>.*?)\s*(?P<unit>rad|deg|°)?\s*$")
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_NAMES = {"pi": math.pi}
#: The longest angle string accepted (``"-2*pi/3 + 0.125 deg"`` is 19 characters).
MAX_ANGLE_LENGTH = 100


def _eval_node(node: ast.AST, text: str) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _NAMES:
        return _NAMES[node.id]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _eval_node(node.left, text), _eval_node(node.right, text)
        if isinstance(node.op, ast.Div) and right == 0.0:
            raise ValueError(f"angle {text!r} divides by zero")
        return _BINARY[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_eval_node(node.operand, text))
    raise ValueError(
        f"angle {text!r} is not understood: write a number of radians, an expression in "
        "numbers and pi such as 'pi/18', or a value with a unit such as '10 deg'")


def parse_angle(value: object) -> float:
    """Return the angle ``value`` in radians.

    Accepts an int or float (radians) or a string as described in the module docstring.
    Raises ``ValueError`` with a message quoting the input when it cannot be parsed or is not finite.
    """
    if isinstance(value, bool):
        raise ValueError(f"angle {value!r} is a boolean, not an angle")
    if isinstance(value, int | float):
        result = float(value)
    elif isinstance(value, str):
        if len(value) > MAX_ANGLE_LENGTH:
            raise ValueError(f"angle {value[:20]!r}… is {len(value)} characters long; an angle "
                             f"string may have at most {MAX_ANGLE_LENGTH}")
        match = _UNIT_RE.match(value.strip())
        expr, unit = match.group("expr"), match.group("unit") or "rad"
        if not expr:
            raise ValueError(f"angle {value!r} has no number")
        try:
            tree = ast.parse(expr, mode="eval")
        except SyntaxError as exc:
            raise ValueError(f"angle {value!r} is not understood: {exc.msg}") from None
        result = _eval_node(tree.body, value) * _UNIT_SCALE[unit]
    else:
        raise ValueError(f"angle {value!r} must be a number (radians) or a string like '10 deg'")
    if not math.isfinite(result):
        raise ValueError(f"angle {value!r} is not finite")
    return result
