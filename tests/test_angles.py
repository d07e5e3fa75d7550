import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from jumpopt.angles import parse_angle


@pytest.mark.parametrize("text, expected", [
    ("pi/18", math.pi / 18), ("-pi/36", -math.pi / 36), ("2*pi/3", 2 * math.pi / 3),
    ("10 deg", math.radians(10)), ("-5°", math.radians(-5)), ("0.1 rad", 0.1),
    (" pi / 4 ", math.pi / 4), ("90deg", math.pi / 2), ("1e-3", 1e-3), (0, 0.0), (0.25, 0.25),
])
def test_parses_numbers_expressions_and_units(text, expected):
    assert parse_angle(text) == pytest.approx(expected, rel=1e-15, abs=1e-18)


@pytest.mark.parametrize("text, message", [
    ("__import__('os').system('true')", "not understood"),
    ("pi/0", "divides by zero"),
    ("ten degrees", "not understood"),
    ("deg", "has no number"),
    ("nan", "not understood"),
    (float("nan"), "not finite"),
    (True, "boolean"),
    ([1.0], "must be a number"),
    ("1e400", "not finite"),
])
def test_rejects_what_is_not_an_angle(text, message):
    with pytest.raises(ValueError, match=message):
        parse_angle(text)


@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_degrees_and_radians_agree(value):
    assert parse_angle(f"{value!r} deg") == pytest.approx(math.radians(value), rel=1e-12, abs=1e-15)
    assert parse_angle(repr(value)) == pytest.approx(value, rel=1e-15, abs=0)


@given(st.integers(min_value=1, max_value=360), st.integers(min_value=-12, max_value=12))
def test_fractions_of_pi(denominator, numerator):
    assert parse_angle(f"{numerator}*pi/{denominator}") == pytest.approx(
        numerator * math.pi / denominator, rel=1e-14, abs=1e-15)
