"""The tower shadow's effect on the thesis's steady load cases: C_P, thrust and the 1P dip.

    python experiments/014_tower_shadow.py [--json FILE] [--cases 1.0 1.4 2.0] [--duration 60]

Each case (thesis table 51, 8 m/s, Ω = 0.673 rad/s) runs twice from its steady equilibrium,
``[wind] tower_shadow = "none"`` and ``"potential"`` (:class:`harpy_jax.wind.TowerShadow`, the
DTU 10 MW radius table 4.15 m at the base, 2.75 m at 115.63 m). Reported: means over the last
three revolutions (C_P, thrust, blade-1 root moments) with and without, their relative change,
and the tower passage of blade 1 over the last revolution: the largest rise of the flapwise root
moment (harpy_jax.sim's root_mx, negative under thrust, so the dip of its magnitude) with the
shadow against without, the azimuth where it happens (0: blade pointing down, in front of the
tower) and its size relative to the mean.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402


def main(argv=None) -> int:
    from harpy_jax import load_turbine
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.simulate import simulate

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--cases", nargs="*", default=["1.0", "1.4", "2.0"])
    p.add_argument("--duration", type=float, default=60.0)
    a = p.parse_args(argv)
    turbine = load_turbine("dtu_10mw")
    out = {"duration_s": a.duration, "tower": {"height_m": np.asarray(turbine.tower.height).tolist(),
                                               "radius_m": np.asarray(turbine.tower.radius).tolist()}}
    for name in a.cases:
        res = {ts: simulate(turbine, thesis_case(name, duration=a.duration, tower_shadow=ts), progress=False)
               for ts in ("none", "potential")}
        n = int(round(3 * 2.0 * math.pi / 0.673 / res["none"].case.dt))
        r = {}
        for key in ("cp", "thrust", "aero_power", "root_mx", "root_my", "tip_flap"):
            m0 = float(np.atleast_1d(np.mean(res["none"][key][-n:], axis=0))[0])
            m1 = float(np.atleast_1d(np.mean(res["potential"][key][-n:], axis=0))[0])
            r[key] = {"none": m0, "potential": m1, "rel_change": m1 / m0 - 1.0 if m0 else None}
        rev = n // 3
        psi = res["none"]["azimuth"][-rev:]
        for key in ("root_mx", "root_mx_aero"):
            d = res["potential"][key][-rev:, 0] - res["none"][key][-rev:, 0]
            i = int(np.argmax(d))
            mean = float(np.mean(res["none"][key][-rev:, 0]))
            r[f"{key}_tower_passage"] = {
                "max_rise_Nm": float(d[i]), "azimuth_deg": float(np.degrees(np.angle(np.exp(1j * psi[i])))),
                "rel_to_mean": float(d[i] / abs(mean)), "largest_drop_Nm": float(d.min()),
            }
        r["wall_s"] = {ts: res[ts].wall_s for ts in res}
        out[name] = r
        print(name, json.dumps(r, indent=1))
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
