"""The optimizer's optimal-control problem, as stages joined by junctions (rockit's shape).

* :mod:`~jumpopt.ocp.scheme`: collocation schemes whose interpolant is the motion itself;
* :mod:`~jumpopt.ocp.mesh`: knot placement, uniform or refined;
* :mod:`~jumpopt.ocp.stages`: the stance and flight stages (variables, transitions, path
  constraints, guesses, interpolants);
* :mod:`~jumpopt.ocp.junctions`: start, take-off, lift-off, touchdown, impact, rest;
* :mod:`~jumpopt.ocp.costs`: the table of named cost terms;
* :mod:`~jumpopt.ocp.transcription`: one transcription assembling the stages a problem names;
* :mod:`~jumpopt.ocp.refine`: adaptive mesh refinement until every check holds between knots.

The solver (IPOPT or FATROP) is chosen separately, by the planner session
(:mod:`jumpopt.optimizer`); both solve the same NLP.
"""
