"""Named planner variants: the plans that a comparison or a sweep runs on one base problem.

A variant is a name and a set of field-path overrides applied to the base problem
(:func:`jumpopt.problem.with_overrides`), e.g. ``{"method": "collocation",
"collocation.objective": "peak_torque"}``. The comparison harness and the sweeps both use them, so
"the heuristic with the y_CoM adjustment" means the same thing everywhere.
"""

from __future__ import annotations

import re
from typing import Annotated, Any

from pydantic import Field, field_validator

from .problem import JumpProblem, with_overrides
from .validation import StrictModel

#: Variant names become folder and column names: letters, digits, ``_``, ``-`` and ``.``, not
#: starting with ``.`` (so never ``..``, nor a hidden or temporary name), at most 64 characters.
VARIANT_NAME = re.compile(r"^[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}$")


class PlanVariant(StrictModel):
    """One plan to run: ``name`` (unique, used in file and column names) and ``overrides``.

    ``robustness`` (sweeps): play each of the variant's plans this many times in MuJoCo under the
    default perturbations (docs/robustness.md) and add the success rate to its row.
    """

    name: str
    overrides: dict[str, Any] = {}
    robustness: Annotated[int, Field(ge=1, le=10_000)] | None = None

    @field_validator("name")
    @classmethod
    def _safe_name(cls, value: str) -> str:
        if not VARIANT_NAME.match(value):
            raise ValueError(f"{value[:80]!r} must use only letters, digits, '_', '-' and '.', "
                             "not start with '.', and have at most 64 characters (it names "
                             "folders and columns)")
        return value

    def apply(self, base: JumpProblem) -> JumpProblem:
        """The base problem with this variant's overrides, validated."""
        return with_overrides(base, self.overrides, source=f"variant {self.name!r}")


#: The paper's heuristic, the same with the y_CoM adjustment (eq. 23), and the optimizer.
STANDARD_VARIANTS: tuple[PlanVariant, ...] = (
    PlanVariant(name="heuristic", overrides={"method": "heuristic", "adjust_com_y": False}),
    PlanVariant(name="heuristic_adjusted", overrides={"method": "heuristic", "adjust_com_y": True}),
    PlanVariant(name="optimized", overrides={"method": "collocation"}),
)
