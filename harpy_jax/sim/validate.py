"""The thesis's load cases 1.0–2.0 (table 51) against its HAWC2 and Harpy numbers (tables 52–57).

Used by ``experiments/001_thesis_load_cases.py`` and ``harpy validate thesis [--json FILE]``.
Each case starts from the steady equilibrium, runs ``duration`` seconds and is reported as means
over the last ``n_rev`` whole revolutions (blade 1 for per-blade channels).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

# Thesis tables 52–57 (Harpy = the thesis's code, HAWC2 = its reference), C_P [-]; table 55 also
# gives the shaft moment M_y [N m] of case 1.3.
THESIS_CP = {
    "1.0": {"harpy": 0.4783, "hawc2": 0.4841},
    "1.1": {"harpy": 0.4772, "hawc2": 0.4783},
    "1.2": {"harpy": 0.4760, "hawc2": 0.4779},
    "1.3": {"harpy": 0.4610, "hawc2": 0.4556},
    "1.4": {"harpy": 0.4623, "hawc2": 0.4669},
    "2.0": {"harpy": 0.4607, "hawc2": 0.4635},
}
THESIS_SHAFT_TORQUE_1_3 = {"harpy": 5.365e6, "hawc2": 5.316e6}
CASES = ("1.0", "1.1", "1.2", "1.3", "1.4", "2.0")


def run_cases(cases=CASES, duration: float = 60.0, n_rev: int = 3, n_sections: int | None = None,
              progress: bool = False, inflow_model: str = "blade", torsion: bool | None = None,
              induction: str = "thesis", json_path=None) -> dict:
    """Simulate the cases; returns ``{case: {cp, thrust_N, shaft_torque_Nm, root_Mx_Nm,
    root_My_Nm (structural root moments of blade 1: aerodynamic + gravity + inertia),
    root_Mx_aero_Nm, root_My_aero_Nm (their aerodynamic parts), tip_flap_m, tip_edge_m, cp_hawc2, cp_harpy_thesis, cp_diff_hawc2_pct, wall_s,
    compile_s}, plus tip_twist_deg where the blades twist}``; ``torsion``: the cases' blade torsion
    (None: the default, on with the flexible structure, i.e. in case 2.0); ``induction``: the
    quasi-steady induction (``Case.induction``: "thesis", "hawc2" or "hawc2_yaw"); ``json_path``:
    where the results so far are written as JSON after each case, so that the cases already run are
    kept if a later one fails (None: not written)."""
    from ..io.turbine_format import load_turbine
    from .case import thesis_case
    from .simulate import simulate, with_sections

    turbine = load_turbine("dtu_10mw")
    if n_sections is not None:
        turbine = with_sections(turbine, n_sections)
    out = {}
    for name in cases:
        res = simulate(turbine, thesis_case(name, duration=duration, inflow_model=inflow_model, torsion=torsion,
                                             induction=induction),
                       progress=progress)
        ch = res.channels
        n = int(round(n_rev * 2.0 * math.pi / 0.673 / res.case.dt))
        n = min(n, len(res.time))

        def m(key):
            return float(np.atleast_1d(np.mean(ch[key][-n:], axis=0))[0])

        r = {"cp": m("cp"), "thrust_N": m("thrust"), "shaft_torque_Nm": m("shaft_torque"),
             "root_Mx_Nm": m("root_mx"), "root_My_Nm": m("root_my"),
             "root_Mx_aero_Nm": m("root_mx_aero"), "root_My_aero_Nm": m("root_my_aero"), "tip_flap_m": m("tip_flap"),
             "tip_edge_m": m("tip_edge"), "yaw_moment_Nm": m("yaw_moment")}
        if "tip_twist" in ch:
            r["tip_twist_deg"] = math.degrees(m("tip_twist"))
        ref = THESIS_CP[name]
        r["cp_hawc2"] = ref["hawc2"]
        r["cp_harpy_thesis"] = ref["harpy"]
        r["cp_diff_hawc2_pct"] = 100.0 * (r["cp"] - ref["hawc2"]) / ref["hawc2"]
        if name == "1.3":
            r["shaft_torque_hawc2_Nm"] = THESIS_SHAFT_TORQUE_1_3["hawc2"]
            r["shaft_torque_diff_hawc2_pct"] = 100.0 * (r["shaft_torque_Nm"] - 5.316e6) / 5.316e6
        r["wall_s"], r["compile_s"], r["duration_s"] = res.wall_s, res.compile_s, duration
        r["inflow_model"] = inflow_model
        r["induction"] = induction
        out[name] = r
        if json_path is not None:
            Path(json_path).write_text(json.dumps(out, indent=2) + "\n")
    return out


def table(results: dict) -> str:
    lines = [f"{'case':5} {'CP':>8} {'HAWC2':>8} {'diff %':>7} {'thesis':>8} {'thrust kN':>10} "
             f"{'torque MNm':>10} {'Mx MNm':>8} {'My MNm':>8} {'flap m':>7} {'edge m':>7}"]
    for k, r in results.items():
        lines.append(f"{k:5} {r['cp']:8.4f} {r['cp_hawc2']:8.4f} {r['cp_diff_hawc2_pct']:7.2f} "
                     f"{r['cp_harpy_thesis']:8.4f} {r['thrust_N'] / 1e3:10.1f} {r['shaft_torque_Nm'] / 1e6:10.3f} "
                     f"{r['root_Mx_Nm'] / 1e6:8.2f} {r['root_My_Nm'] / 1e6:8.2f} {r['tip_flap_m']:7.2f} "
                     f"{r['tip_edge_m']:7.2f}")
    if "1.3" in results and "shaft_torque_diff_hawc2_pct" in results["1.3"]:
        lines.append(f"1.3 shaft torque vs HAWC2 5.316e6 N m: {results['1.3']['shaft_torque_diff_hawc2_pct']:+.2f} %")
    return "\n".join(lines)
