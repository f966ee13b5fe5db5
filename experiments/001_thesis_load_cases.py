"""The thesis's load cases 1.0, 1.1, 1.2, 1.3, 1.4 and 2.0 (table 51) against HAWC2 (tables 52–57).

    python experiments/001_thesis_load_cases.py [--json FILE] [--duration S] [--figure PNG]
        [--induction thesis|hawc2|hawc2_yaw]

Also ``harpy validate thesis [--json FILE]``. Means over the last three whole revolutions.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from harpy_jax.sim.validate import CASES, run_cases, table  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None)
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--cases", nargs="*", default=list(CASES))
    p.add_argument("--figure", default=None, help="write a bar chart of C_P against HAWC2")
    p.add_argument("--inflow-model", default="blade", choices=["blade", "grid"],
                   help="dynamic inflow following the blade sections (thesis) or on a fixed polar grid (HAWC2)")
    p.add_argument("--torsion", action=argparse.BooleanOptionalAction, default=None,
                   help="blade torsion on/off (default: on with the flexible structure, i.e. case 2.0)")
    p.add_argument("--induction", default="thesis", choices=["thesis", "hawc2", "hawc2_yaw"],
                   help="quasi-steady induction: the thesis's yawed momentum + Glauert (default), HAWC2's "
                        "a(C_T) polynomial normal to the rotor, or that with Madsen's reduction in yaw")
    a = p.parse_args(argv)
    res = run_cases(a.cases, duration=a.duration, inflow_model=a.inflow_model, torsion=a.torsion,
                    induction=a.induction, json_path=a.json)  # written after each case
    print(table(res))
    if a.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ks = list(res)
        x = range(len(ks))
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.bar([i - 0.27 for i in x], [res[k]["cp"] for k in ks], 0.27, label="harpy-jax")
        ax.bar(list(x), [res[k]["cp_hawc2"] for k in ks], 0.27, label="HAWC2 (thesis)")
        ax.bar([i + 0.27 for i in x], [res[k]["cp_harpy_thesis"] for k in ks], 0.27, label="Harpy (thesis)")
        ax.set_xticks(list(x), ks)
        ax.set_ylim(0.44, 0.49)
        ax.set_ylabel("C_P")
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.figure, dpi=120)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
