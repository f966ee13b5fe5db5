"""Step wind on the flexible, closed-loop DTU 10 MW (issue 6, item 4): the staircase of the htc
step-wind case from 8 to 20 m/s, and small steps for the pitch loop's closed-loop damping.

* **Staircase**: uniform wind (no shear, no turbulence) from 8 to 20 m/s in 1 m/s steps, each
  held ``--step-duration`` s (the htc ``DTU_10MW_RWT_v9_stepwind.htc``: 41 s, ramps of 1 s; here 1-s
  ramps too). The flexible turbine of the simulator (FE blade modes, tower-top springs, two-mass
  drivetrain through θ_sy, Øye dynamic inflow and stall, tilt and cone), free rotor.
  Measured: the time after each step above rated (new wind ≥ 12 m/s) until the generator speed
  stays within 2 % of rated, the largest deviation, and whether an oscillation is sustained (the
  peak-to-peak of the rotor speed over the last 10 s of a step against that over its first 20 s).
* **Small steps**: +``--small-step`` m/s at 14, 17 and 20 m/s from the steady operating point, one
  vmapped batch; the closed-loop damping ratio and frequency of the pitch loop are the fit of
  A e^{−σt} sin(ω_d t + φ) + c to the rotor speed after the step (ζ = σ/√(σ² + ω_d²)), against the
  design ζ.

Controller: :meth:`harpy_jax.control.VariableSpeedPitchController.tuned_for` with the project's
steady BEM torque (:func:`harpy_jax.control.tuning.steady_torque`, rigid rotor): K from its λ_opt
and C_P,opt, the pitch schedule fitted from ``jax.grad`` of its torque over pitch with the wake
frozen (3.117; ``--wake equilibrium`` for the quasi-static derivative, which gives K₁ ≈ 0.6° and a
limit cycle at 12–15 m/s), K_P, K_I placing the pitch loop's poles at 0.06 Hz and ζ = 0.7 (DTU's
design values) with the speed filter's, the actuator's and half a sample's lags, the aerodynamic
damping −∂Q/∂Ω compensated (scheduled linearly in pitch); torque loop 0.05 Hz / 0.7; constant
torque above rated; pitch 0–25°, 8 °/s.

``--induction thesis|hawc2`` (default ``thesis``): the time simulation's quasi-steady induction
(``Case.induction``) and, matching it (:data:`harpy_jax.aero.unsteady_bem.STEADY_A_CT`, read as
``model.bem.steady_a_ct``), the momentum relation (``a_ct``) of the steady BEM the controller is
tuned on, as in experiment 003. JSON ``settings.induction``, ``settings.steady_a_ct``.

Usage: ``python experiments/004_step_wind.py [--json FILE] [--plot FILE] [--step-duration S]
[--induction thesis|hawc2]``
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

import harpy_jax as hj  # noqa: E402
from harpy_jax.aero.unsteady_bem import INDUCTIONS  # noqa: E402
from harpy_jax.control import FreeRotor, VariableSpeedPitchController  # noqa: E402
from harpy_jax.sim.case import Case  # noqa: E402
from harpy_jax.sim.model import Schedule, initial_state  # noqa: E402
from harpy_jax.sim.simulate import build, run, with_sections  # noqa: E402
from harpy_jax.wind import AbstractWind  # noqa: E402


class StepWind(AbstractWind):
    """Uniform wind along the shaft (+y0) whose speed follows a piecewise-linear schedule."""

    speed: Schedule

    def velocity(self, x0, t):
        v = self.speed(t)
        u = jnp.stack([jnp.zeros_like(v), v, jnp.zeros_like(v)])
        return jnp.broadcast_to(u, x0.shape)

    def hub_speed(self, t):
        return self.speed(t)


def staircase(levels, hold, ramp=1.0, t0=0.0):
    """Knots of a staircase: ``levels[k]`` from ``t0 + k·hold`` (ramped over ``ramp`` s)."""
    t, v = [0.0], [levels[0]]
    for k in range(1, len(levels)):
        ts = t0 + k * hold
        t += [ts, ts + ramp]
        v += [levels[k - 1], levels[k]]
    return np.asarray(t), np.asarray(v)


def damping_from_response(t, y, f0=0.06):
    f = lambda t, a, s, w, ph, c: a * np.exp(-s * t) * np.sin(w * t + ph) + c  # noqa: E731
    p0 = [np.max(np.abs(y - y[-1])), 0.3, 2 * np.pi * f0, 0.0, y[-1]]
    (a, s, w, ph, c), _ = curve_fit(f, t, y, p0=p0, maxfev=20000)
    return s / math.hypot(s, w), math.hypot(s, w) / (2 * math.pi), float(np.std(y - f(t, a, s, w, ph, c)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--plot")
    ap.add_argument("--step-duration", type=float, default=40.0, help="hold time of each staircase level [s]")
    ap.add_argument("--small-step", type=float, default=0.2, help="size of the small steps [m/s]")
    ap.add_argument("--small-duration", type=float, default=45.0, help="length of the small-step runs [s]")
    ap.add_argument("--sections", type=int, default=0, help="resample the blade to N sections (0: the turbine's 40)")
    ap.add_argument("--rigid", action="store_true")
    ap.add_argument("--skip-staircase", action="store_true")
    ap.add_argument("--wake", default="frozen", choices=("frozen", "equilibrium"),
                    help="wake of the derivatives the gain schedule and pitch gains are fitted from")
    ap.add_argument("--induction", default="thesis", choices=INDUCTIONS,
                    help="the time simulation's quasi-steady induction AND the momentum relation of the "
                    "steady BEM the controller is tuned on (STEADY_A_CT: thesis -> a_ct 'glauert', "
                    "hawc2 -> 'hawc2'); default thesis")
    args = ap.parse_args(argv)
    t_start = time.time()

    turbine = hj.load_turbine("dtu_10mw")
    if args.sections:
        turbine = with_sections(turbine, args.sections)
    from harpy_jax.control.tuning import steady_torque

    zeta_design, f_design = 0.7, 0.06
    dt = 0.02
    case = Case(duration=10.0, dt=dt, wind_speed=8.0, flexible=not args.rigid, induction=args.induction)
    model, op = build(turbine, case)
    # the steady BEM the controller is tuned on, with the momentum relation of the model's induction
    a_ct = model.bem.steady_a_ct
    torque = steady_torque(turbine, a_ct=a_ct)
    ctrl = VariableSpeedPitchController.tuned_for(turbine, torque, pitch_frequency=f_design, pitch_damping=zeta_design,
                                                  dt=dt, wake=args.wake)
    op = eqx.tree_at(lambda o: o.control, op, FreeRotor.from_turbine(turbine, ctrl), is_leaf=lambda x: x is None)
    omega_r = float(turbine.controller.rated_rotor_speed)
    n_g = float(turbine.drivetrain.gearbox_ratio)
    keys = ("rotor_speed", "generator_speed", "pitch", "aero_power", "electrical_power", "thrust", "wind_speed",
            "tower_top_y", "generator_torque")

    def simulate(wind, n_steps):
        o = eqx.tree_at(lambda x: x.wind, op, wind)
        s0 = initial_state(model, o)
        _, out, _ = run(model, s0, o, n_steps)
        return {k: out[k] for k in keys}

    result = {"settings": {"dt": dt, "flexible": not args.rigid, "sections": int(turbine.planform.span.shape[0]),
                           "torsion": bool(model.torsion is not None),
                           "induction": model.bem.induction, "steady_a_ct": a_ct,
                           "design_zeta": zeta_design, "design_f_hz": f_design,
                           "controller": f"VariableSpeedPitchController.tuned_for(steady BEM a_ct={a_ct!r}, 0.06 Hz, 0.7, "
                           f"dt, wake={args.wake!r})",
                           "optimal_mode_gain_Nm_s2": float(ctrl.optimal_mode_gain),
                           "pitch_kp": float(ctrl.pitch_kp), "pitch_ki": float(ctrl.pitch_ki),
                           "pitch_kp_aero": float(ctrl.pitch_kp_aero), "pitch_ki_aero": float(ctrl.pitch_ki_aero),
                           "pitch_kp_aero_slope": float(ctrl.pitch_kp_aero_slope),
                           "pitch_ki_aero_slope": float(ctrl.pitch_ki_aero_slope),
                           "kk1_deg": float(math.degrees(1.0 / ctrl.inv_k1)) if float(ctrl.inv_k1) else None,
                           "kk2_deg2": float(math.degrees(1.0) ** 2 / ctrl.inv_k2) if float(ctrl.inv_k2) else None,
                           "machine": "2-core CPU shared by ~7 engineers (timings indicative)"}}

    # -- small steps (one vmapped batch)
    bases = np.asarray([14.0, 17.0, 20.0])
    t_step = 5.0
    n_small = int(round(args.small_duration / dt))
    knots_t = np.asarray([0.0, t_step, t_step + dt])
    winds = StepWind(Schedule(time=jnp.asarray(np.tile(knots_t, (bases.size, 1))),
                              value=jnp.asarray(np.stack([bases, bases, bases + args.small_step], 1))))
    t0 = time.time()
    small = jax.jit(jax.vmap(lambda w: simulate(w, n_small)))(winds)
    small = jax.tree_util.tree_map(np.asarray, small)
    wall_small = time.time() - t0
    tt = np.arange(n_small) * dt
    rows = []
    for i, v in enumerate(bases):
        m = tt >= t_step + 2 * dt
        z, fn, resid = damping_from_response(tt[m] - t_step, small["rotor_speed"][i][m], f_design)
        rows.append(dict(wind_m_s=float(v), step_m_s=args.small_step, zeta=z, f_hz=fn, fit_residual_rad_s=resid,
                         zeta_error=z - zeta_design))
        print(f"small step at {v:4.1f} m/s: ζ = {z:.3f} (design {zeta_design}), f = {fn:.4f} Hz (design {f_design})")
    result["small_steps"] = rows
    result["max_abs_zeta_error"] = float(max(abs(r["zeta_error"]) for r in rows))
    result["settings"]["wall_s_small_steps"] = wall_small

    # -- staircase
    if not args.skip_staircase:
        levels = np.arange(8.0, 20.5, 1.0)
        hold = args.step_duration
        kt, kv = staircase(levels, hold)
        n_stair = int(round(len(levels) * hold / dt))
        t0 = time.time()
        out = jax.jit(lambda w: simulate(w, n_stair))(StepWind(Schedule(time=jnp.asarray(kt), value=jnp.asarray(kv))))
        out = jax.tree_util.tree_map(np.asarray, out)
        wall_stair = time.time() - t0
        t = np.arange(n_stair) * dt
        g = out["generator_speed"] / (n_g * omega_r)
        steps = []
        for k in range(1, len(levels)):
            ts, te = k * hold, (k + 1) * hold
            seg = (t >= ts) & (t < te)
            dev = np.abs(g[seg] - 1.0)
            outside = np.nonzero(dev > 0.02)[0]
            rec = float(t[seg][outside[-1]] + dt - ts) if outside.size else 0.0
            early = (t >= ts) & (t < ts + 20.0)
            late = (t >= te - 10.0) & (t < te)
            om = out["rotor_speed"]
            steps.append(dict(
                wind_m_s=float(levels[k]), above_rated=bool(levels[k] >= 12.0),
                recovery_2pct_s=rec, max_dev_pct=float(100 * dev.max()),
                p2p_first20s_rpm=float(np.ptp(om[early]) * 30 / math.pi),
                p2p_last10s_rpm=float(np.ptp(om[late]) * 30 / math.pi),
                mean_last10s_rpm=float(np.mean(om[late]) * 30 / math.pi),
                mean_pitch_last10s_deg=float(np.degrees(np.mean(out["pitch"][late]))),
                mean_power_last10s_W=float(np.mean(out["electrical_power"][late])),
            ))
            print(f"step to {levels[k]:4.1f} m/s: back within 2 % after {rec:5.1f} s, max dev "
                  f"{100 * dev.max():5.2f} %, p2p Ω last 10 s {steps[-1]['p2p_last10s_rpm']:.4f} rpm")
        above = [s for s in steps if s["above_rated"]]
        result["staircase"] = {
            "levels_m_s": levels.tolist(), "hold_s": hold, "steps": steps,
            "max_recovery_above_rated_s": float(max(s["recovery_2pct_s"] for s in above)),
            "sustained_oscillation": bool(any(s["p2p_last10s_rpm"] > max(0.5 * s["p2p_first20s_rpm"], 0.01)
                                              for s in steps)),
            "all_finite": bool(np.all(np.isfinite(out["rotor_speed"]))),
        }
        result["settings"]["wall_s_staircase"] = wall_stair
        print(f"max recovery above rated {result['staircase']['max_recovery_above_rated_s']:.1f} s (target 15 s); "
              f"sustained oscillation: {result['staircase']['sustained_oscillation']}")
        if args.plot:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(5, 1, figsize=(11, 12), sharex=True)
            ax[0].plot(t, out["wind_speed"]); ax[0].set_ylabel("wind [m/s]")
            ax[1].plot(t, out["generator_speed"] * 30 / math.pi); ax[1].set_ylabel("generator speed [rpm]")
            r = n_g * omega_r * 30 / math.pi
            for f in (0.98, 1.02):
                ax[1].axhline(r * f, color="k", lw=0.5, ls="--")
            ax[2].plot(t, np.degrees(out["pitch"])); ax[2].set_ylabel("pitch [deg]")
            ax[3].plot(t, out["electrical_power"] / 1e6, label="electrical")
            ax[3].plot(t, out["aero_power"] / 1e6, label="aerodynamic", lw=0.6)
            ax[3].set_ylabel("power [MW]"); ax[3].legend(fontsize=8)
            ax[4].plot(t, out["tower_top_y"]); ax[4].set_ylabel("tower top fore-aft [m]")
            ax[4].set_xlabel("time [s]")
            for a in ax:
                a.grid(alpha=0.3)
            fig.suptitle("DTU 10 MW, flexible, closed loop: step wind 8 → 20 m/s")
            fig.tight_layout()
            fig.savefig(args.plot, dpi=110)
            plt.close(fig)
            p2 = str(Path(args.plot).with_name(Path(args.plot).stem + "_small_steps.png"))
            fig, ax = plt.subplots(1, 1, figsize=(8, 4))
            for i, v in enumerate(bases):
                ax.plot(tt, small["rotor_speed"][i] * 30 / math.pi - omega_r * 30 / math.pi,
                        label=f"{v:g} → {v + args.small_step:g} m/s")
            ax.set(xlabel="time [s]", ylabel="Ω − Ω_r [rpm]", title="small steps: pitch-loop response")
            ax.legend(); ax.grid(alpha=0.3)
            fig.tight_layout(); fig.savefig(p2, dpi=110); plt.close(fig)
    result["settings"]["wall_s_total"] = time.time() - t_start
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
