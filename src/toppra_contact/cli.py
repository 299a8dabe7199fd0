"""The ``toppra-contact`` command line.

``toppra-contact plan TASK.toml [--gridpoints N] [--json] [--out FILE.npz]``

Bad input prints one line on stderr and exits with status 2; only a bug gives
a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from .exceptions import ToppraContactError
from .planner import plan_contour
from .task import load_task
from .trajectory import ContourPlan

EXIT_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2, as for any bad input
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="toppra-contact", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    plan = commands.add_parser("plan", help="plan a contour-following task")
    plan.add_argument("task", type=Path, help="task file (TOML)")
    plan.add_argument("--gridpoints", type=int, help="override [solver] gridpoints")
    plan.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    plan.add_argument("--out", type=Path, help="write densely sampled arrays to this .npz file")
    return parser


def format_summary(plan: ContourPlan, name: str) -> str:
    """A short human-readable summary of a plan."""
    d = plan.durations
    entry, exit = plan.transitions[0], plan.transitions[-1]

    def how(tr) -> str:
        return ("tangent" if tr.tangent else "not tangent") + (", at rest" if tr.rest else ", moving")

    lines = [
        f"{name}: tf = {plan.tf:.4f} s",
        f"  approach {d['approach']:.4f} s | contact {d['contact']:.4f} s | retract {d['retract']:.4f} s",
        f"  entry  s = {entry.s:.4f}, t = {plan.t_entry:.4f} s: {how(entry)}, impulse {entry.impulse:.3g}",
        f"  exit   s = {exit.s:.4f}, t = {plan.t_exit:.4f} s: {how(exit)}",
    ]
    if len(plan.laws) > 1 or plan.laws[0].chosen or plan.laws[0].friction:
        for k, c in enumerate(plan.summary()["contacts"], 1):
            force = c["normal_force"]
            lines.append(
                f"  contact {k}: t = {c['t_entry']:.4f} to {c['t_exit']:.4f} s, normal force "
                f"{force['min']:.4g} to {force['max']:.4g} N{' (chosen)' if c['force_chosen'] else ''}"
                f", friction {c['friction']:g}"
            )
    lines.append(f"  {plan.gridpoints.size} gridpoints, TOPP-RA in {plan.solve_seconds:.3f} s")
    return "\n".join(lines)


def _plan(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    plan = plan_contour(task, args.gridpoints)
    if args.out is not None:
        np.savez(args.out, **plan.sample())
    if args.json:
        print(json.dumps(plan.summary()))
    else:
        print(format_summary(plan, str(args.task)))
        if args.out is not None:
            print(f"  samples written to {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.getLogger("toppra").setLevel(logging.ERROR)  # its retries are not the user's business
    try:
        return _plan(args)
    except ToppraContactError as exc:
        print(f"toppra-contact: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:
        print(f"toppra-contact: error: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
