"""``harpy validate thesis [--json FILE] [--induction MODEL] [--inflow-model blade|grid]``: the thesis's
load cases against HAWC2."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["thesis"], help="thesis: load cases 1.0–2.0 of table 51")
    parser.add_argument("--json", default=None, help="write the results as JSON")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time per case [s]")
    parser.add_argument("--induction", choices=("thesis", "hawc2", "hawc2_yaw"), default="thesis",
                        help="quasi-steady induction (Case.induction; default: the thesis's)")
    parser.add_argument("--inflow-model", choices=("blade", "grid"), default="blade",
                        help="dynamic inflow following the blade sections (the thesis's, default) or on a "
                             "fixed polar grid (HAWC2's); with --induction hawc2 every case's C_P is within "
                             "1 %% of the thesis's HAWC2 value")


def run(args: argparse.Namespace) -> int:
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..sim.validate import run_cases, table

    res = run_cases(duration=args.duration, progress=True, induction=args.induction,
                    inflow_model=args.inflow_model, json_path=args.json)
    print(table(res))
    return 0
