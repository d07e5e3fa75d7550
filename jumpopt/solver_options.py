"""The IPOPT options a problem file may set (``collocation.ipopt_options``): an allowlist.

Problem files are untrusted input: they travel between machines (a sweep on a Dask cluster, a
file from another lab), so an option that names a file (``output_file``, ``option_file_name``,
...) would let a problem read or overwrite files the user never named. Only numerical options
are accepted: tolerances, iteration and time limits, the barrier parameter's strategy and
settings, scaling, initialisation, the print level, and the linear solver among those this
build of IPOPT really has (:func:`linear_solver_available` probes them). Each value is checked
for its type and range here, so IPOPT never sees an option it would refuse.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

#: Linear solvers IPOPT may be built with (:func:`linear_solver_available` probes one).
KNOWN_LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "pardiso",
                        "pardisomkl", "spral", "wsmp")


@dataclass(frozen=True)
class OptionKind:
    """The values one option takes: ``number`` (finite float), ``integer`` or ``choice``;
    ``low``/``high`` bound numbers (``low`` exclusive when ``open_low``)."""

    kind: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    choices: tuple[str, ...] = ()

    def number(self, value: Any) -> Any:
        """``value`` as IPOPT takes it (a number written as text, such as YAML's ``1e-6``, as a
        float); ``ValueError`` says what is wrong with it."""
        if self.kind != "choice" and isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise ValueError(f"must be a number, got {_short(value)!r}") from None
        problem = self.check(value)
        if problem is not None:
            raise ValueError(problem)
        return int(value) if self.kind == "integer" else value

    def check(self, value: Any) -> str | None:
        """None when ``value`` is valid, else what is wrong with it."""
        if self.kind == "choice":
            if value not in self.choices:
                return f"must be one of {list(self.choices)}, got {_short(value)!r}"
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be a number, got {_short(value)!r}"
        if self.kind == "integer" and not (isinstance(value, int) or float(value).is_integer()):
            return f"must be a whole number, got {value!r}"
        if not math.isfinite(value):
            return f"must be a finite number, got {value!r}"
        if self.low is not None and (value <= self.low if self.open_low else value < self.low):
            return f"must be {'>' if self.open_low else '≥'} {self.low:g}, got {value!r}"
        if self.high is not None and value > self.high:
            return f"must be ≤ {self.high:g}, got {value!r}"
        return None


_POSITIVE = OptionKind("number", low=0.0, open_low=True)
_NONNEGATIVE = OptionKind("number", low=0.0)
_FRACTION = OptionKind("number", low=0.0, high=1.0, open_low=True)
_COUNT = OptionKind("integer", low=0)
_YES_NO = OptionKind("choice", choices=("yes", "no"))

#: Every option a problem may set, with its values (``linear_solver`` is checked separately).
ALLOWED_OPTIONS: dict[str, OptionKind] = {
    # termination
    "tol": _POSITIVE, "max_iter": _COUNT, "max_wall_time": _POSITIVE, "max_cpu_time": _POSITIVE,
    "dual_inf_tol": _POSITIVE, "constr_viol_tol": _POSITIVE, "compl_inf_tol": _POSITIVE,
    "acceptable_tol": _POSITIVE, "acceptable_iter": _COUNT,
    "acceptable_dual_inf_tol": _POSITIVE, "acceptable_constr_viol_tol": _POSITIVE,
    "acceptable_compl_inf_tol": _POSITIVE, "acceptable_obj_change_tol": _NONNEGATIVE,
    "diverging_iterates_tol": _POSITIVE, "s_max": _POSITIVE,
    # barrier parameter
    "mu_strategy": OptionKind("choice", choices=("monotone", "adaptive")),
    "mu_oracle": OptionKind("choice", choices=("probing", "loqo", "quality-function")),
    "mu_init": _POSITIVE, "mu_min": _POSITIVE, "mu_max": _POSITIVE, "mu_target": _NONNEGATIVE,
    "mu_max_fact": _POSITIVE, "mu_linear_decrease_factor": OptionKind(
        "number", low=0.0, high=1.0, open_low=True),
    "mu_superlinear_decrease_power": OptionKind("number", low=1.0, high=2.0, open_low=True),
    "barrier_tol_factor": _POSITIVE, "adaptive_mu_globalization": OptionKind(
        "choice", choices=("kkt-error", "obj-constr-filter", "never-monotone-mode")),
    "mu_allow_fast_monotone_decrease": _YES_NO, "mehrotra_algorithm": _YES_NO,
    # scaling, bounds and initialisation
    "nlp_scaling_method": OptionKind(
        "choice", choices=("none", "gradient-based", "equilibration-based")),
    "nlp_scaling_max_gradient": _POSITIVE, "obj_scaling_factor": OptionKind("number"),
    "bound_relax_factor": _NONNEGATIVE, "honor_original_bounds": _YES_NO,
    "bound_push": _POSITIVE, "bound_frac": OptionKind("number", low=0.0, high=0.5,
                                                      open_low=True),
    "slack_bound_push": _POSITIVE, "slack_bound_frac": OptionKind("number", low=0.0, high=0.5,
                                                                  open_low=True),
    "bound_mult_init_val": _POSITIVE,
    "bound_mult_init_method": OptionKind("choice", choices=("constant", "mu-based")),
    "constr_mult_init_max": _NONNEGATIVE,
    "fixed_variable_treatment": OptionKind(
        "choice", choices=("make_parameter", "make_parameter_nodual", "make_constraint",
                           "relax_bounds")),
    "warm_start_init_point": _YES_NO, "warm_start_bound_push": _POSITIVE,
    "warm_start_bound_frac": OptionKind("number", low=0.0, high=0.5, open_low=True),
    "warm_start_slack_bound_push": _POSITIVE,
    "warm_start_slack_bound_frac": OptionKind("number", low=0.0, high=0.5, open_low=True),
    "warm_start_mult_bound_push": _POSITIVE, "warm_start_mult_init_max": _POSITIVE,
    # step computation, line search, restoration
    "hessian_approximation": OptionKind("choice", choices=("exact", "limited-memory")),
    "limited_memory_max_history": _COUNT,
    "linear_system_scaling": OptionKind("choice", choices=("none", "mc19", "slack-based")),
    "mumps_pivtol": OptionKind("number", low=0.0, high=1.0),
    "mumps_mem_percent": _COUNT, "mumps_pivot_order": OptionKind("integer", low=0, high=7),
    "mumps_permuting_scaling": OptionKind("integer", low=0, high=7),
    "mumps_scaling": OptionKind("integer", low=-2, high=77),
    "max_soc": _COUNT, "kappa_d": _NONNEGATIVE,
    "line_search_method": OptionKind("choice", choices=("filter", "cg-penalty", "penalty")),
    "accept_every_trial_step": _YES_NO, "watchdog_shortened_iter_trigger": _COUNT,
    "alpha_for_y": OptionKind("choice", choices=(
        "primal", "bound-mult", "min", "max", "full", "min-dual-infeas", "safer-min-dual-infeas",
        "primal-and-full", "dual-and-full", "acceptor")),
    "recalc_y": _YES_NO, "expect_infeasible_problem": _YES_NO, "start_with_resto": _YES_NO,
    "required_infeasibility_reduction": OptionKind("number", low=0.0, high=1.0),
    "max_resto_iter": _COUNT, "jac_c_constant": _YES_NO, "jac_d_constant": _YES_NO,
    "hessian_constant": _YES_NO, "check_derivatives_for_naninf": _YES_NO,
    # output to the terminal only (never to a file)
    "print_level": OptionKind("integer", low=0, high=12), "sb": _YES_NO,
    "print_frequency_iter": OptionKind("integer", low=1),
}


#: The linear solver every CasADi build of IPOPT has.
DEFAULT_LINEAR_SOLVER = "mumps"
_PROBE = """
import sys, casadi
x = casadi.SX.sym("x")
options = {"print_time": False, "error_on_fail": False,
           "ipopt": {"print_level": 0, "sb": "yes", "linear_solver": sys.argv[1]}}
solver = casadi.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1) ** 2}, options)
solver(x0=0.0)
sys.exit(0 if solver.stats().get("success") else 1)
"""


@functools.cache
def linear_solver_available(name: str) -> bool:
    """Whether this IPOPT build can run the linear solver ``name`` (one of
    :data:`KNOWN_LINEAR_SOLVERS`).

    Probed once per process by solving min (x − 1)² in a child process: loading a missing
    solver's library can crash the process that tries (it does for ``pardiso`` here).
    """
    if name == DEFAULT_LINEAR_SOLVER:
        return True
    if name not in KNOWN_LINEAR_SOLVERS:
        return False
    try:
        probe = subprocess.run([sys.executable, "-c", _PROBE, name], capture_output=True,
                               timeout=60, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return probe.returncode == 0


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value) if not isinstance(value, str) else value
    return text if len(text) <= limit else text[:limit] + "…"


def check_ipopt_options(options: dict[str, Any]) -> dict[str, Any]:
    """``options`` with every value as IPOPT takes it, if every key is allowed and every value
    valid; else ``ValueError`` naming the first bad option (unknown, naming a file, or out of
    range)."""
    checked: dict[str, Any] = {}
    for name, value in options.items():
        if name == "linear_solver":
            if not isinstance(value, str) or not linear_solver_available(value):
                raise ValueError(f"{name}: {_short(value)} is not available in this IPOPT build "
                                 f"(known solvers: {list(KNOWN_LINEAR_SOLVERS)}; "
                                 f"{DEFAULT_LINEAR_SOLVER!r} is always there)")
            checked[name] = value
            continue
        kind = ALLOWED_OPTIONS.get(name)
        if kind is None:
            reason = ("it names a file, and a problem file may not read or write files"
                      if "file" in name else "it is not one of the numerical options a problem "
                      "may set")
            raise ValueError(f"{_short(name)}: option refused: {reason} (allowed: tolerances, "
                             "iteration and time limits, mu_* settings, scaling, linear_solver, "
                             "print_level; see jumpopt.solver_options.ALLOWED_OPTIONS)")
        try:
            checked[name] = kind.number(value)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    return checked
