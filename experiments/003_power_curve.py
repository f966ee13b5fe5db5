"""Closed-loop power curve of the flexible DTU 10 MW (issue 6, item 4), against HAWCStab2 and the
DTU report.

Steady uniform winds from 4 to 25 m/s in 1 m/s steps, all in ONE ``jax.vmap``-ed batch of
:func:`harpy_jax.sim.simulate.run` over the wind speed: the flexible turbine of the simulator
(generated structural equations, blade FE modes, tower-top springs, two-mass drivetrain through
θ_sy), Øye dynamic inflow and stall, the turbine's tilt and cone, no shear, a free rotor closed by
:class:`harpy_jax.control.VariableSpeedPitchController` with the DTU 10 MW defaults
(``from_turbine``: K Ω² (3.99) with λ = 8.5 — the region-2 operating line of the reference
``dtu10mw.opt``, Ω R / V = 8.50 at 7–10 m/s (the xlsx's 7.5 would run 12 % slower than the
references) — and C_P at that λ from the project's own steady BEM, minimum speed 6 rpm, PI torque and gain-scheduled PI pitch KP 1.5, KI 0.64, KK 14°, constant torque above rated,
pitch rate 8 °/s) and, as the DTU controller of the htc files does (its ``wptable``), a minimum
pitch against the filtered hub wind speed in the minimum-speed region: the C_P-optimal pitch of
the project's steady BEM at 6 rpm
(:meth:`~harpy_jax.control.VariableSpeedPitchController.with_min_pitch_schedule`;
``--no-min-pitch-schedule`` holds 0°). Each run starts at the controller's steady operating point
(:func:`harpy_jax.sim.model.initial_state`) and the means are taken over the last
``--average`` seconds, once settled.

``--induction thesis|hawc2`` (default ``thesis``) picks the aerodynamics end to end: the time
simulation's quasi-steady induction (``Case.induction``: yawed momentum with Glauert's correction,
or HAWC2's a(C_T) polynomial of Madsen et al. 2020) and, with the matching momentum relation
(:data:`harpy_jax.aero.unsteady_bem.STEADY_A_CT`, read as ``model.bem.steady_a_ct``: ``a_ct =
"glauert"`` or ``"hawc2"``), every steady BEM of the experiment: K's C_P at λ, the minimum-pitch
table at 6 rpm and the decomposition below. JSON ``settings.induction``, ``settings.steady_a_ct``.

JSON: ``{"wind_m_s", "power_W" (aerodynamic), "electrical_power_W", "rotor_speed_rpm",
"pitch_deg", "thrust_N", "cp", "std_rotor_speed_rpm", "comparison": {...}}``.

References (``../shared/reference/DTU_10MW_RWT/reference_results``, skipped if absent):
``hawcstab2_wetb/dtu10mw_v1.pwr`` (HAWCStab2, flexible: P aerodynamic [kW], T [kN], pitch [deg],
speed [rpm]), ``hawcstab2_wetb/dtu10mw.opt`` (pitch, speed) and ``power_curve/
DTU_Reference_v1_10MW_178.csv`` (the DTU report: P [kW] aerodynamic, 10.64 MW = 10 MW / 0.94 above
rated, T [kN]). Targets: power within 2 % at 5–25 m/s, rated (≥ 12 m/s) within 1 %, rotor speed
2 %, pitch 1°, thrust 3 %.

**Where a difference from the .pwr comes from** (JSON ``decomposition``, per wind): with the
project's steady BEM (:func:`harpy_jax.aero.steady.steady_state`, uniform axial wind, as
experiment 007; rigid, or with the same quasi-static blade torsion as the simulation when it has
it), P_ours / P_ref = (P_BEM(.pwr's Ω, θ) / P_ref) · (P_BEM(our Ω, θ) / P_BEM(.pwr's
Ω, θ)) · (P_ours / P_BEM(our Ω, θ)): the *aerodynamic model* at HAWCStab2's operating point, the
*controller's set points* (our mean rotor speed and pitch against HAWCStab2's), and the rest (*the
simulation*: flexibility, tilt and cone, dynamic inflow and stall settled). Likewise the thrust.

Usage: ``python experiments/003_power_curve.py [--json FILE] [--plot FILE] [--duration S]
[--average S] [--induction thesis|hawc2]``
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
from harpy_jax.aero.unsteady_bem import INDUCTIONS  # noqa: E402
from harpy_jax.control import FreeRotor, VariableSpeedPitchController  # noqa: E402
from harpy_jax.sim.case import Case  # noqa: E402
from harpy_jax.sim.model import initial_state  # noqa: E402
from harpy_jax.sim.simulate import build, run, with_sections  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HARPY_SHARED", REPO.parent / "shared")) / "reference"
RES = SHARED / "DTU_10MW_RWT" / "reference_results"


def region2_cp(turbine, tsr, wind=8.0, a_ct="glauert"):
    """C_P of the project's steady BEM (rigid rotor, pitch 0, momentum relation ``a_ct``) at
    tip-speed ratio ``tsr``."""
    from harpy_jax.aero.steady import steady_state

    om = tsr * wind / float(turbine.rotor.tip_radius)
    return float(steady_state(turbine, wind, om, 0.0, a_ct=a_ct).cp)


def closed_loop(turbine, case, tsr, cp=None, min_pitch_schedule=True, min_pitch_winds=None):
    """``(model, op, cp)``: model and operation of ``case`` with the DTU 10 MW controller closing
    the loop, and the C_P of its K (``cp``, or the steady BEM's at ``tsr`` when None).

    The controller is designed on the steady BEM with the momentum relation of the time model's
    induction (``model.bem.steady_a_ct``, :data:`harpy_jax.aero.unsteady_bem.STEADY_A_CT`:
    ``case.induction`` "thesis" → ``a_ct="glauert"``, "hawc2" → "hawc2"): K's C_P at λ and the
    minimum-pitch table (at ``min_pitch_winds``, default that of ``with_min_pitch_schedule``)."""
    from harpy_jax.control.tuning import steady_torque

    model, op = build(turbine, case)
    a_ct = model.bem.steady_a_ct
    cp = region2_cp(turbine, tsr, a_ct=a_ct) if cp is None else cp
    ctrl = VariableSpeedPitchController.from_turbine(turbine, tsr_opt=tsr, cp_opt=cp)
    if min_pitch_schedule:
        # The C_P-optimal pitch of the simulated blade: with the torsion the model twists under load,
        # so the table comes from the steady BEM with the same quasi-static torsion.
        opts = {} if model.torsion is None else {"torsion": model.torsion}
        ctrl = ctrl.with_min_pitch_schedule(steady_torque(turbine, a_ct=a_ct, **opts), winds=min_pitch_winds)
    op = eqx.tree_at(lambda o: o.control, op, FreeRotor.from_turbine(turbine, ctrl), is_leaf=lambda x: x is None)
    return model, op, cp


def read_pwr(path):
    a = np.loadtxt(path, comments="#")
    return {"wind": a[:, 0], "power_W": a[:, 1] * 1e3, "thrust_N": a[:, 2] * 1e3, "pitch_deg": a[:, 8],
            "rpm": a[:, 9]}


def read_opt(path):
    a = np.loadtxt(path, skiprows=1)
    return {"wind": a[:, 0], "pitch_deg": a[:, 1], "rpm": a[:, 2]}


def read_report(path):
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    return {"wind": a[:, 0], "power_W": a[:, 1] * 1e3, "thrust_N": a[:, 3] * 1e3}


def compare(res, wind):
    """Differences with the references at their wind speeds; every miss listed."""
    out, misses = {}, []
    w = np.asarray(wind)

    def at(v):
        i = np.nonzero(np.isclose(w, v))[0]
        return int(i[0]) if i.size else None

    refs = {}
    if (RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr").is_file():
        refs["dtu10mw_v1.pwr"] = read_pwr(RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr")
    if (RES / "hawcstab2_wetb" / "dtu10mw.opt").is_file():
        refs["dtu10mw.opt"] = read_opt(RES / "hawcstab2_wetb" / "dtu10mw.opt")
    if (RES / "power_curve" / "DTU_Reference_v1_10MW_178.csv").is_file():
        refs["DTU_Reference_v1_10MW_178.csv"] = read_report(RES / "power_curve" / "DTU_Reference_v1_10MW_178.csv")
    for name, ref in refs.items():
        rows = []
        for k, v in enumerate(ref["wind"]):
            i = at(v)
            if i is None or v < 5.0 - 1e-9:
                continue
            row = {"wind_m_s": float(v)}
            if "power_W" in ref:
                row["power_rel"] = res["power_W"][i] / ref["power_W"][k] - 1.0
                tol = 0.01 if v >= 12.0 else 0.02
                if abs(row["power_rel"]) > tol:
                    misses.append(f"{name} power at {v:g} m/s: {100 * row['power_rel']:+.2f} % (target {100 * tol:g} %)")
            if "thrust_N" in ref:
                row["thrust_rel"] = res["thrust_N"][i] / ref["thrust_N"][k] - 1.0
                if abs(row["thrust_rel"]) > 0.03:
                    misses.append(f"{name} thrust at {v:g} m/s: {100 * row['thrust_rel']:+.2f} % (target 3 %)")
            if "rpm" in ref:
                row["rotor_speed_rel"] = res["rotor_speed_rpm"][i] / ref["rpm"][k] - 1.0
                if abs(row["rotor_speed_rel"]) > 0.02:
                    misses.append(f"{name} rotor speed at {v:g} m/s: {100 * row['rotor_speed_rel']:+.2f} % (target 2 %)")
            if "pitch_deg" in ref:
                row["pitch_diff_deg"] = res["pitch_deg"][i] - ref["pitch_deg"][k]
                if abs(row["pitch_diff_deg"]) > 1.0:
                    misses.append(f"{name} pitch at {v:g} m/s: {row['pitch_diff_deg']:+.2f} deg (target 1 deg)")
            rows.append(row)
        out[name] = rows
    # rated held: electrical power within 1 % of 10 MW above rated
    for i, v in enumerate(w):
        if v >= 12.0:
            rel = res["electrical_power_W"][i] / 10.0e6 - 1.0
            if abs(rel) > 0.01:
                misses.append(f"electrical power at {v:g} m/s: {100 * rel:+.2f} % of 10 MW (target 1 %)")
    out["misses"] = misses
    return out


def decompose(res, turbine, torsion=None, a_ct="glauert"):
    """Per wind of the .pwr (5–25 m/s): the relative power and thrust differences split into the
    aerodynamic model, the controller's set points and the simulation (module docstring); the
    steady BEM with ``torsion`` (the simulation's quasi-static torsion) when given and the momentum
    relation ``a_ct`` (that of the simulation's induction, ``model.bem.steady_a_ct``)."""
    from harpy_jax.aero.steady import steady_state, turbine_section_polars

    path = RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr"
    if not path.is_file():
        return None
    ref = read_pwr(path)
    sp = turbine_section_polars(turbine)
    opts = {"a_ct": a_ct} | ({} if torsion is None else {"torsion": torsion})
    w = np.asarray(res["wind_m_s"])
    rows = []
    for k, v in enumerate(ref["wind"]):
        i = np.nonzero(np.isclose(w, v))[0]
        if v < 5.0 - 1e-9 or not i.size:
            continue
        i = int(i[0])
        b_ref = steady_state(turbine, v, ref["rpm"][k] * math.pi / 30, math.radians(ref["pitch_deg"][k]), polars=sp,
                             **opts)
        b_our = steady_state(turbine, v, res["rotor_speed_rpm"][i] * math.pi / 30, math.radians(res["pitch_deg"][i]),
                             polars=sp, **opts)
        row = {"wind_m_s": float(v)}
        for key, ours, b1, b0, r in (("power", res["power_W"][i], float(b_our.power_W), float(b_ref.power_W),
                                      ref["power_W"][k]),
                                     ("thrust", res["thrust_N"][i], float(b_our.thrust_N), float(b_ref.thrust_N),
                                      ref["thrust_N"][k])):
            row[f"{key}_total_pct"] = 100 * (ours / r - 1.0)
            row[f"{key}_aero_model_pct"] = 100 * (b0 / r - 1.0)
            row[f"{key}_controller_pct"] = 100 * (b1 / b0 - 1.0)
            row[f"{key}_simulation_pct"] = 100 * (ours / b1 - 1.0)
        row["pitch_diff_deg"] = res["pitch_deg"][i] - ref["pitch_deg"][k]
        row["rotor_speed_diff_pct"] = 100 * (res["rotor_speed_rpm"][i] / ref["rpm"][k] - 1.0)
        rows.append(row)
    return rows


def plot(res, cmp_refs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = res["wind_m_s"]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    refs = {}
    if (RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr").is_file():
        refs["HAWCStab2 .pwr"] = read_pwr(RES / "hawcstab2_wetb" / "dtu10mw_v1.pwr")
    if (RES / "power_curve" / "DTU_Reference_v1_10MW_178.csv").is_file():
        refs["DTU report"] = read_report(RES / "power_curve" / "DTU_Reference_v1_10MW_178.csv")
    for a, key, scale, label in ((ax[0, 0], "power_W", 1e-6, "aerodynamic power [MW]"),
                                 (ax[0, 1], "thrust_N", 1e-3, "thrust [kN]"),
                                 (ax[1, 0], "rotor_speed_rpm", 1.0, "rotor speed [rpm]"),
                                 (ax[1, 1], "pitch_deg", 1.0, "pitch [deg]")):
        a.plot(w, np.asarray(res[key]) * scale, "o-", label="harpy-jax (closed loop, flexible)")
        rk = {"rotor_speed_rpm": "rpm"}.get(key, key)
        for name, ref in refs.items():
            if rk in ref:
                a.plot(ref["wind"], np.asarray(ref[rk]) * scale, "x--", label=name)
        a.set(xlabel="wind speed [m/s]", ylabel=label)
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--plot")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time per wind [s]")
    ap.add_argument("--average", type=float, default=25.0, help="averaging window at the end [s]")
    ap.add_argument("--winds", type=float, nargs="*", default=[float(v) for v in range(4, 26)])
    ap.add_argument("--sections", type=int, default=0, help="resample the blade to N sections (0: the turbine's 40)")
    ap.add_argument("--rigid", action="store_true", help="rigid turbine instead of flexible")
    ap.add_argument("--torsion", action=argparse.BooleanOptionalAction, default=None,
                    help="quasi-static blade torsion (harpy_jax.sim.torsion); default: the Case default")
    ap.add_argument("--tsr", type=float, default=8.5,
                    help="region-2 tip-speed ratio of K (3.99); default 8.5, the operating line of dtu10mw.opt")
    ap.add_argument("--cp", type=float, default=None,
                    help="C_P of K (3.99); default: the project's steady BEM at --tsr, 8 m/s, pitch 0")
    ap.add_argument("--no-min-pitch-schedule", action="store_true",
                    help="hold the minimum pitch at 0 deg (no table against the wind speed)")
    ap.add_argument("--induction", default="thesis", choices=INDUCTIONS,
                    help="the time simulation's quasi-steady induction (case [aero] induction) AND the "
                    "momentum relation of the steady BEM that designs the controller and decomposes "
                    "the difference (STEADY_A_CT: thesis -> a_ct 'glauert', hawc2 -> 'hawc2'); default thesis")
    args = ap.parse_args(argv)

    t_start = time.time()
    turbine = hj.load_turbine("dtu_10mw")
    if args.sections:
        turbine = with_sections(turbine, args.sections)
    case = Case(duration=args.duration, wind_speed=8.0, flexible=not args.rigid, shear_exponent=0.0,
                induction=args.induction)
    if args.torsion is not None:
        case = case.replace(torsion=args.torsion)
    model, op, cp = closed_loop(turbine, case, args.tsr, args.cp, not args.no_min_pitch_schedule)
    a_ct = model.bem.steady_a_ct
    ctrl = op.control.controller
    n_steps = case.n_steps
    n_avg = int(round(args.average / case.dt))
    winds = jnp.asarray(args.winds)

    def one(v):
        o = eqx.tree_at(lambda x: x.wind.speed, op, v)
        s0 = initial_state(model, o)
        _, out, _ = run(model, s0, o, n_steps)
        tail = {k: out[k][-n_avg:] for k in ("aero_power", "electrical_power", "rotor_speed", "pitch", "thrust")}
        means = {k: jnp.mean(x) for k, x in tail.items()}
        means["std_rotor_speed"] = jnp.std(tail["rotor_speed"])
        means["omega0"] = s0.rotor_speed
        means["finite"] = jnp.all(jnp.isfinite(out["rotor_speed"]))
        return means

    t0 = time.time()
    m = jax.jit(jax.vmap(one))(winds)
    m = jax.tree_util.tree_map(np.asarray, m)
    wall = time.time() - t0
    rho = float(model.bem.rho)
    area = math.pi * float(turbine.rotor.tip_radius) ** 2
    w = np.asarray(args.winds)
    res = {
        "wind_m_s": w.tolist(),
        "power_W": m["aero_power"].tolist(),
        "electrical_power_W": m["electrical_power"].tolist(),
        "rotor_speed_rpm": (m["rotor_speed"] * 30.0 / math.pi).tolist(),
        "pitch_deg": np.degrees(m["pitch"]).tolist(),
        "thrust_N": m["thrust"].tolist(),
        "cp": (m["aero_power"] / (0.5 * rho * area * w**3)).tolist(),
        "std_rotor_speed_rpm": (m["std_rotor_speed"] * 30.0 / math.pi).tolist(),
        "initial_rotor_speed_rpm": (m["omega0"] * 30.0 / math.pi).tolist(),
        "all_finite": bool(np.all(m["finite"])),
    }
    res["comparison"] = compare(res, w)
    res["decomposition"] = decompose(res, turbine, model.torsion, a_ct)
    res["settings"] = {"duration_s": args.duration, "average_s": args.average, "dt": case.dt,
                       "flexible": not args.rigid, "torsion": bool(model.torsion is not None),
                       "induction": model.bem.induction, "steady_a_ct": a_ct,
                       "sections": int(turbine.planform.span.shape[0]),
                       "controller": f"VariableSpeedPitchController.from_turbine(tsr_opt={args.tsr}, cp_opt={cp:.5f})"
                       + ("" if args.no_min_pitch_schedule else f".with_min_pitch_schedule(steady BEM, a_ct={a_ct!r}"
                          + (", torsion" if model.torsion is not None else "") + ")"),
                       "cp_opt": cp, "optimal_mode_gain_Nm_s2": float(ctrl.optimal_mode_gain),
                       "min_pitch_schedule": None if not ctrl.has_min_pitch_schedule else {
                           "wind_m_s": np.asarray(ctrl.min_pitch_wind).tolist(),
                           "pitch_deg": np.degrees(np.asarray(ctrl.min_pitch_table)).tolist()},
                       "batch": "one jax.vmap over the wind speeds", "wall_s_compile_and_run": wall,
                       "wall_s_total": time.time() - t_start,
                       "machine": "2-core CPU (timings indicative)"}
    print(f"{'V':>5s} {'P_aero MW':>10s} {'P_el MW':>8s} {'rpm':>6s} {'pitch':>6s} {'T kN':>7s} {'cp':>6s}")
    for i, v in enumerate(w):
        print(f"{v:5.1f} {res['power_W'][i] / 1e6:10.4f} {res['electrical_power_W'][i] / 1e6:8.4f} "
              f"{res['rotor_speed_rpm'][i]:6.3f} {res['pitch_deg'][i]:6.2f} {res['thrust_N'][i] / 1e3:7.1f} "
              f"{res['cp'][i]:6.4f}")
    print("misses:", *res["comparison"]["misses"], sep="\n  ")
    if res["decomposition"]:
        print("power / thrust vs .pwr [%]: total = aero model + controller set points + simulation (products)")
        for r in res["decomposition"]:
            print(f"{r['wind_m_s']:5.1f}  P {r['power_total_pct']:+6.2f} = {r['power_aero_model_pct']:+6.2f} "
                  f"{r['power_controller_pct']:+6.2f} {r['power_simulation_pct']:+6.2f}   T {r['thrust_total_pct']:+6.2f}"
                  f" = {r['thrust_aero_model_pct']:+6.2f} {r['thrust_controller_pct']:+6.2f} "
                  f"{r['thrust_simulation_pct']:+6.2f}   dθ {r['pitch_diff_deg']:+5.2f}°")
    print(f"wall {wall:.0f} s (compile + run)")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    if args.plot:
        plot(res, res["comparison"], args.plot)


if __name__ == "__main__":
    main()
