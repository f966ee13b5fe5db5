"""Blade torsion (quasi-static elastic twist, :mod:`harpy_jax.sim.torsion`) against HAWCStab2's
flexible-vs-rigid evidence on the DTU 10 MW.

1. **Steady points of the simulator** at HAWCStab2's operating points of ``dtu10mw_v1.pwr``
   (its pitch and rotor speed, 5–25 m/s): the equilibrium that every run starts from
   (:func:`harpy_jax.sim.model.initial_state`: induction, static deflection and, with torsion,
   the elastic twist iterated together; ψ = 0, the turbine's tilt and cone, uniform wind), its
   aerodynamic power and thrust from :func:`~harpy_jax.sim.model.rotor_loads`, for the flexible
   turbine without and with torsion (and with torsion but without the bent-blade coupling), against
   the .pwr; the tip twist.
2. **Rated pitch at 15 m/s**: the pitch that :func:`harpy_jax.sim.model.operating_point` finds for
   rated power at 15 m/s (undeformed, prebent blade at ψ = 0, the DTU 10 MW controller's rated
   torque) without and with torsion; HAWC2S's own flex − rigid difference is
   10.282° − 10.819° = −0.537° (``lac_course_hawc2s/data/dtu_10mw_flex.opt`` vs
   ``dtu_10mw_rigid.opt``).
3. **The one-step lag's loop gain**: the spectral radius of ∂G/∂θ_el, G the map from the elastic
   twist to the twist of the resulting loads (induction and deflection held), at the 11 m/s point:
   the time step's fixed-point iteration θ_k+1 = G(θ_k) converges where it is below 1.

Usage: ``HARPY_SHARED=/work/shared python experiments/015_blade_torsion.py [--json FILE]
[--sections N]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import harpy_jax as hj  # noqa: E402
from harpy_jax.sim import model as sm  # noqa: E402
from harpy_jax.sim.case import Case  # noqa: E402
from harpy_jax.sim.simulate import build, with_sections  # noqa: E402
from harpy_jax.sim.torsion import QuasiStaticTorsion  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HARPY_SHARED", REPO.parent / "shared")) / "reference"
RES = SHARED / "DTU_10MW_RWT" / "reference_results"
LAC = SHARED / "DTU_10MW_RWT" / "lac_course_hawc2s" / "data"


def read_pwr(path):
    a = np.loadtxt(path, comments="#")
    return {"wind": a[:, 0], "power_W": a[:, 1] * 1e3, "thrust_N": a[:, 2] * 1e3, "pitch_deg": a[:, 8],
            "rpm": a[:, 9]}


def steady_points(model, op, winds, rpm, pitch_deg):
    """Aerodynamic power, thrust and tip twist at the equilibrium of each (wind, Ω, pitch)."""

    def one(v, om, th):
        o = eqx.tree_at(lambda x: (x.wind.speed, x.rotor_speed, x.pitch), op,
                        (v, sm.Schedule.constant(om), sm.Schedule.constant(th)))
        s0 = sm.initial_state(model, o)
        _, out, _ = sm.rates(model, s0, o)
        tip = jnp.zeros((3,)) if s0.torsion is None else s0.torsion[:, -1]
        return out["aero_power"], out["thrust"], tip, out["tip_flap"]

    return jax.tree_util.tree_map(np.asarray, jax.jit(jax.vmap(one))(
        jnp.asarray(winds), jnp.asarray(rpm) * math.pi / 30.0, jnp.radians(jnp.asarray(pitch_deg))))


def rated_pitch(model, turbine, wind):
    """The pitch [deg] of the controller's operating point at ``wind`` (operating_point)."""
    from harpy_jax.control import FreeRotor, VariableSpeedPitchController

    case = Case(duration=1.0, wind_speed=wind, flexible=False)
    _, op = build(turbine, case)
    ctrl = VariableSpeedPitchController.from_turbine(turbine, tsr_opt=8.5, cp_opt=0.47)
    op = eqx.tree_at(lambda o: o.control, op, FreeRotor.from_turbine(turbine, ctrl), is_leaf=lambda x: x is None)
    om, th, _ = jax.jit(lambda m, o: sm.operating_point(m, o, differentiable=False))(model, op)
    return float(np.degrees(th)), float(om * 30 / math.pi)


def loop_gain(model, op):
    """Spectral radius of ∂G/∂θ_el at the equilibrium (induction and deflection held)."""
    s0 = sm.initial_state(model, op)

    def g(th):
        s = eqx.tree_at(lambda x: x.torsion, s0, th)
        om, pitch, kin, ev = sm.aero_of(model, s, op)
        return sm.elastic_twist(model, kin, ev, pitch, th)

    jac = jax.jacfwd(lambda x: g(x.reshape(s0.torsion.shape)).ravel())(s0.torsion.ravel())
    resid = float(jnp.max(jnp.abs(g(s0.torsion) - s0.torsion)))
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(jac))))), resid


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--sections", type=int, default=0, help="resample the blade to N sections (0: the turbine's 40)")
    args = ap.parse_args(argv)
    t_start = time.time()
    turbine = hj.load_turbine("dtu_10mw")
    if args.sections:
        turbine = with_sections(turbine, args.sections)
    pwr = read_pwr(RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr")
    keep = pwr["wind"] >= 5.0 - 1e-9
    winds, rpm, pitch = pwr["wind"][keep], pwr["rpm"][keep], pwr["pitch_deg"][keep]
    case = Case(duration=1.0, wind_speed=8.0, flexible=True, torsion=False)
    model0, op = build(turbine, case)
    variants = {
        "flexible": model0,
        "flexible_torsion": eqx.tree_at(lambda m: m.torsion, model0, QuasiStaticTorsion.from_turbine(turbine),
                                        is_leaf=lambda x: x is None),
        "flexible_torsion_no_bent_coupling": eqx.tree_at(
            lambda m: m.torsion, model0, QuasiStaticTorsion.from_turbine(turbine, geometric=False),
            is_leaf=lambda x: x is None),
    }
    res = {"wind_m_s": winds.tolist(), "pwr_power_W": pwr["power_W"][keep].tolist(),
           "pwr_thrust_N": pwr["thrust_N"][keep].tolist(), "steady": {}}
    for name, model in variants.items():
        p, t, tip, flap = steady_points(model, op, winds, rpm, pitch)
        res["steady"][name] = {
            "power_W": p.tolist(), "thrust_N": t.tolist(), "tip_twist_deg": np.degrees(tip[:, 0]).tolist(),
            "tip_flap_m": flap[:, 0].tolist(),
            "power_rel_pwr_pct": (100 * (p / pwr["power_W"][keep] - 1)).tolist(),
            "thrust_rel_pwr_pct": (100 * (t / pwr["thrust_N"][keep] - 1)).tolist(),
        }
    base, tors = res["steady"]["flexible"], res["steady"]["flexible_torsion"]
    res["torsion_effect_pct"] = {
        "power": (100 * (np.asarray(tors["power_W"]) / np.asarray(base["power_W"]) - 1)).tolist(),
        "thrust": (100 * (np.asarray(tors["thrust_N"]) / np.asarray(base["thrust_N"]) - 1)).tolist(),
    }
    rigid_model, _ = build(turbine, Case(duration=1.0, flexible=False))
    rigid_tors = eqx.tree_at(lambda m: m.torsion, rigid_model, QuasiStaticTorsion.from_turbine(turbine),
                             is_leaf=lambda x: x is None)
    th0, om0 = rated_pitch(rigid_model, turbine, 15.0)
    th1, om1 = rated_pitch(rigid_tors, turbine, 15.0)
    res["rated_pitch_15_m_s"] = {"without_torsion_deg": th0, "with_torsion_deg": th1, "change_deg": th1 - th0,
                                 "hawc2s_flex_minus_rigid_deg": 10.282308 - 10.819196,
                                 "rotor_speed_rpm": [om0, om1]}
    i11 = int(np.nonzero(np.isclose(winds, 11.0))[0][0])
    o11 = eqx.tree_at(lambda x: (x.wind.speed, x.rotor_speed, x.pitch), op,
                      (jnp.asarray(11.0), sm.Schedule.constant(rpm[i11] * math.pi / 30),
                       sm.Schedule.constant(math.radians(pitch[i11]))))
    rho, resid = loop_gain(variants["flexible_torsion"], o11)
    res["loop_gain_11_m_s"] = {"spectral_radius": rho, "equilibrium_residual_rad": resid}
    res["settings"] = {"sections": int(turbine.planform.span.shape[0]), "wall_s": time.time() - t_start,
                       "operating_points": "dtu10mw_v1.pwr pitch and rotor speed",
                       "machine": "2-core CPU shared by other engineers (timings indicative)"}
    print(f"{'V':>5s} {'dP flex':>8s} {'dP tors':>8s} {'dT flex':>8s} {'dT tors':>8s} {'tip tw':>7s}  [% vs .pwr, deg]")
    nb = res["steady"]["flexible_torsion_no_bent_coupling"]
    for i, v in enumerate(winds):
        print(f"{v:5.1f} {base['power_rel_pwr_pct'][i]:+8.2f} {tors['power_rel_pwr_pct'][i]:+8.2f} "
              f"{base['thrust_rel_pwr_pct'][i]:+8.2f} {tors['thrust_rel_pwr_pct'][i]:+8.2f} "
              f"{tors['tip_twist_deg'][i]:7.3f} (no bent coupling {nb['tip_twist_deg'][i]:6.3f})")
    print("rated pitch at 15 m/s:", res["rated_pitch_15_m_s"])
    print("loop gain at 11 m/s:", res["loop_gain_11_m_s"])
    print(f"wall {res['settings']['wall_s']:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
