"""Benchmark of the optimized whole jump (push-off, flight, landing) as a process, as ratios to
``python -c "import casadi, numpy"`` measured in the same run.

``jumpopt solve`` on ``problems/full_jump/{flat,tilt_plus10deg,tilt_minus10deg}.yaml`` with
``method: collocation`` and ``phases: [pushoff, flight, landing]`` (written to a scratch folder,
the robot by absolute path), with a filled solver cache and Python's bytecode cache (the untimed
first runs fill both). Every
figure is the median of interleaved repeats (one repeat runs every configuration once, in turn),
printed beside the bare import, with the plan's whole-jump iterations and refinement rounds read
from its ``summary.json``. ``--before CHECKOUT`` times the same problems with the code of an
earlier checkout (run from that folder, its own filled cache; e.g. ``git worktree add --detach
/tmp/before 7172717``).

``--warm`` adds the flat jump at a tilt of 1°, from the heuristic's plan and with ``--warm-start``
the flat jump's result (a re-plan after a small change); with ``--jit`` as well, the same re-plan
compiled, from the compiled flat jump's result.

``--jit`` adds this code with ``collocation.jit: true``, its compiled library loaded from the solver
cache (``--jit-cache``, default the user's: the one compile, about 80 s, is not timed and serves
later runs).

Run from the repository root: ``python benchmarks/bench_whole_jump.py [--repeats 3]
[--before CHECKOUT] [--jit]``. Other processes inflate the times: the load average is printed.
The medians are written to ``results/benchmarks/bench_whole_jump.json`` (``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from _timing import RESULTS, machine, row, write_medians
from bench_process import BARE, BYTECODE, interleaved, process_time

REPO = Path(__file__).resolve().parents[1]
TILTS = ("flat", "tilt_plus10deg", "tilt_minus10deg")


def whole_jump_file(name: str, scratch: Path, checkout: Path, jit: bool = False,
                    tilt: str | None = None) -> Path:
    """``problems/full_jump/NAME.yaml`` of ``checkout`` as a whole-jump problem in ``scratch``
    (``jit``: with ``collocation.jit: true``; ``tilt``: at that tilt instead)."""
    source = checkout / "problems" / "full_jump" / f"{name}.yaml"
    lines = []
    for line in source.read_text(encoding="utf-8").splitlines():
        if line.startswith("robot:"):
            line = f"robot: {checkout / 'problems' / 'robots' / 'miyadaira2018.yaml'}"
        elif line.startswith("phases:"):
            line = "phases: [pushoff, flight, landing]\nmethod: collocation"
            if jit:
                line += "\ncollocation: {jit: true}"
        elif line.startswith("tilt:") and tilt is not None:
            line = f"tilt: {tilt}"
        lines.append(line)
    suffix = ("_jit" if jit else "") + (f"_{tilt.replace(' ', '')}" if tilt else "")
    path = scratch / f"{checkout.name}_{name}{suffix}.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def jit_cache_folder() -> Path:
    """The solver cache a user's ``jumpopt`` uses (``$JUMPOPT_CACHE_DIR`` or the default)."""
    from jumpopt.solvercache import cache_folder

    return cache_folder()


def solve_command(problem: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "jumpopt", "solve", str(problem), "--out", str(out)]


def iterations(out: Path) -> str:
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    refinement = summary["details"]["refinement"]
    return (f"{refinement['iterations']} iterations, {max(len(refinement['rounds']) - 1, 0)} "
            f"refinement re-solves, flight knots {refinement['knots']['flight']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--before", type=Path, help="a checkout of an earlier commit, timed too")
    parser.add_argument("--warm", action="store_true",
                        help="also the flat jump at 1 deg, from the heuristic and with "
                             "--warm-start the 0 deg result")
    parser.add_argument("--jit", action="store_true",
                        help="also this code with collocation.jit: true (compiled evaluation)")
    parser.add_argument("--jit-cache", type=Path, default=None,
                        help="solver cache of the --jit rows (default: the user's, so that the "
                             "one compile, about 80 s, serves later runs)")
    parser.add_argument("--json", default=str(RESULTS / "bench_whole_jump.json"))
    args = parser.parse_args(argv)
    start = machine()
    checkouts = {"now": REPO} | ({"before": args.before.resolve()} if args.before else {})
    print("machine:", start)
    with tempfile.TemporaryDirectory(prefix="bench_whole_jump_") as folder:
        scratch = Path(folder)
        BYTECODE["prefix"] = scratch / "pycache"       # as installed: .pyc files, filled untimed
        configurations = {BARE: lambda: process_time(
            [sys.executable, "-c", "import casadi, numpy"], scratch / "bare")}
        notes = {}
        for label, checkout in checkouts.items():
            cache = scratch / f"cache_{label}"
            for name in TILTS:
                command = solve_command(whole_jump_file(name, scratch, checkout),
                                        scratch / f"out_{label}_{name}")
                process_time(command, cache, cwd=checkout)          # fill the cache, untimed
                key = f"jumpopt solve {name} whole jump, {label} ({checkout}), filled cache"
                configurations[key] = (lambda c=command, k=cache, w=checkout:
                                       process_time(c, k, cwd=w))
                notes[key] = iterations(scratch / f"out_{label}_{name}")
        if args.warm:
            source = scratch / "out_warm_source"
            process_time(solve_command(whole_jump_file("flat", scratch, REPO), source),
                         scratch / "cache_now")
            for warm in (False, True):
                out = scratch / f"out_1deg_{warm}"
                command = solve_command(whole_jump_file("flat", scratch, REPO, tilt="1 deg"), out)
                command += ["--warm-start", str(source)] if warm else []
                process_time(command, scratch / "cache_now")        # untimed
                key = ("jumpopt solve flat whole jump at 1 deg, now, filled cache"
                       + (", --warm-start the 0 deg result" if warm else ""))
                configurations[key] = lambda c=command: process_time(c, scratch / "cache_now")
                notes[key] = iterations(out)
        if args.jit:
            cache = args.jit_cache or jit_cache_folder()
            for name in TILTS:
                out = scratch / f"out_jit_{name}"
                command = solve_command(whole_jump_file(name, scratch, REPO, jit=True), out)
                process_time(command, cache)        # compiles once per machine, untimed
                key = f"jumpopt solve {name} whole jump, now, collocation.jit, compiled library cached"
                configurations[key] = lambda c=command, k=cache: process_time(c, k)
                notes[key] = iterations(out)
            if args.warm:                    # the same structure as the flat jump: no compile
                out = scratch / "out_jit_1deg_warm"
                command = solve_command(whole_jump_file("flat", scratch, REPO, jit=True,
                                                        tilt="1 deg"), out)
                command += ["--warm-start", str(scratch / "out_jit_flat")]
                process_time(command, cache)
                key = ("jumpopt solve flat whole jump at 1 deg, now, collocation.jit, compiled "
                       "library cached, --warm-start the 0 deg result")
                configurations[key] = lambda c=command, k=cache: process_time(c, k)
                notes[key] = iterations(out)
        medians = interleaved(configurations, args.repeats)
    references = {BARE: medians[BARE]}
    print(f"medians of {args.repeats} interleaved repeats; load average now {os.getloadavg()}")
    for name, value in medians.items():
        print(f"  {name}: {value:.3f} s = {value / references[BARE]:.1f}x the bare import"
              + (f" ({notes[name]})" if name in notes else ""))
    write_medians(args.json, "bench_whole_jump", start, references,
                  {name: row(value, BARE, references, **({"plan": notes[name]} if name in notes
                                                         else {}))
                   for name, value in medians.items()}, repeats=args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
