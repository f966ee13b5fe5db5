"""Experiment 006: blade design with the steady BEM's implicit gradients (issue 7, item 4).

    python experiments/006_blade_design.py [--json FILE] [--iters N] [--ct-max X]

The DTU 10 MW blade's chord and twist are each changed by a smooth curve of a few control points
(Bernstein polynomials in s/L of degree K, without the root term, so the root is unchanged):

    c(s) = c₀(s) · (1 + Σ_{k=1..K} p_k b_k(s/L)),    β(s) = β₀(s) + Σ_{k=1..K} q_k b_k(s/L),

and the rigid rotor's C_P at tip-speed ratio λ = 7.5 (8 m/s, Ω = 7.5·8/R, pitch 0; the thesis's
operating point, Ω = 0.673 rad/s) is maximised under a thrust limit C_T ≤ C_T,max (default: the
baseline blade's C_T, i.e. no more thrust) and a chord limit max c ≤ max c₀ (transport), with
optax's adam on a quadratic-penalty objective, the gradients coming from the steady BEM through
``jax.lax.custom_root`` (implicit function theorem, one solve per gradient). Bounds: |p_k| ≤ 0.3,
|q_k| ≤ 3°, by projection after each step. The gradient at the start is checked against central
finite differences.

Then the baseline and the design are checked in the time simulation (``--sim-duration`` s,
default 60 s, the same operating point and the turbine's own tilt and cone, uniform wind, dynamic
inflow and dynamic stall on), rigid and flexible (the generated structure): C_P and C_T as means
over the last three revolutions, and the design's C_P gain in each. ``--sim-duration 0`` skips it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import harpy_jax as hj  # noqa: E402
from harpy_jax.aero.steady import steady_bem, turbine_section_polars  # noqa: E402

DEG = math.pi / 180.0


def bernstein(x: np.ndarray, K: int) -> np.ndarray:
    """Bernstein basis b_k(x), k = 1..K, of degree K: shape (K, len(x))."""
    return np.stack([math.comb(K, k) * x**k * (1 - x) ** (K - k) for k in range(1, K + 1)])


def time_check(tb, pf_design, wind: float, omega: float, duration: float):
    """C_P, C_T of the baseline and the design in the time simulation, rigid and flexible: means over
    the last three revolutions of ``duration`` s at the design's operating point (None if 0)."""
    if duration <= 0:
        return None
    from harpy_jax.sim.case import Case
    from harpy_jax.sim.simulate import simulate

    n_rev = 3
    out = {"duration_s": duration, "averaged_over": f"last {n_rev} revolutions"}
    for flexible in (False, True):
        row = {}
        for label, tbx in (("baseline", tb), ("design", eqx.tree_at(lambda t: t.planform, tb, pf_design))):
            case = Case(name=f"006 {label}", wind_speed=wind, rotor_speed=omega, pitch=0.0,
                        duration=duration, flexible=flexible)
            res = simulate(tbx, case, progress=False)
            n = min(int(round(n_rev * 2.0 * math.pi / omega / case.dt)), len(res.time))
            row[label] = {k: float(np.mean(res.channels[k][-n:])) for k in ("cp", "ct")}
            row[label]["wall_s"] = res.wall_s
            print(f"  time simulation ({'flexible' if flexible else 'rigid'}, {duration:.0f} s) {label}: "
                  f"CP = {row[label]['cp']:.5f}, CT = {row[label]['ct']:.5f}")
        row["cp_gain_rel"] = row["design"]["cp"] / row["baseline"]["cp"] - 1.0
        row["ct_change_rel"] = row["design"]["ct"] / row["baseline"]["ct"] - 1.0
        out["flexible" if flexible else "rigid"] = row
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="FILE", default=None)
    ap.add_argument("--iters", type=int, default=300)
    ap.add_argument("--K", type=int, default=4, help="control points per curve (default 4)")
    ap.add_argument("--tsr", type=float, default=7.5)
    ap.add_argument("--wind", type=float, default=8.0)
    ap.add_argument("--ct-max", type=float, default=None, help="default: the baseline C_T")
    ap.add_argument("--lr", type=float, default=0.005)
    ap.add_argument("--sim-duration", type=float, default=60.0,
                    help="time simulation of baseline and design [s]; 0 skips it")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()

    tb = hj.load_turbine("dtu_10mw")
    sp = turbine_section_polars(tb)
    pf0 = tb.planform
    R = float(tb.rotor.tip_radius)
    U = jnp.asarray(args.wind)
    omega = jnp.asarray(args.tsr * args.wind / R)
    x = np.asarray(pf0.span) / float(pf0.span[-1])
    basis = jnp.asarray(bernstein(x, args.K))
    c0, b0 = pf0.chord, pf0.twist
    c_max0 = float(jnp.max(c0))
    scale_q = 1.0 * DEG  # twist parameters in degrees

    def design(params):
        p, q = params["chord"], params["twist"]
        chord = c0 * (1.0 + p @ basis)
        twist = b0 + scale_q * (q @ basis)
        return eqx.tree_at(lambda f: (f.chord, f.twist), pf0, (chord, twist))

    def perf(params):
        pf = design(params)
        r = steady_bem(tb.rotor, pf, sp, U, omega, 0.0)
        return r.cp, r.ct, jnp.max(pf.chord)

    zero = {"chord": jnp.zeros(args.K), "twist": jnp.zeros(args.K)}
    perf_j = jax.jit(perf)
    cp0, ct0, _ = perf_j(zero)
    ct_max = float(ct0) if args.ct_max is None else args.ct_max

    # gradient check at the start: d(C_P, C_T)/d(params) by reverse mode against central differences
    jac = jax.jit(jax.jacrev(lambda prm: jnp.stack(perf(prm)[:2])))(zero)
    h = 1e-6
    errs = []
    for name in ("chord", "twist"):
        for k in range(args.K):
            e = jnp.zeros(args.K).at[k].set(h)
            plus = jnp.stack(perf_j(dict(zero, **{name: zero[name] + e}))[:2])
            minus = jnp.stack(perf_j(dict(zero, **{name: zero[name] - e}))[:2])
            fd = np.asarray((plus - minus) / (2 * h))
            ad = np.asarray(jac[name][:, k])
            errs.append(np.max(np.abs(ad - fd) / np.maximum(np.abs(fd), 1e-12)))
    grad_rel_err = float(np.max(errs))
    print(f"baseline: CP = {float(cp0):.5f}, CT = {float(ct0):.5f} at lambda = {args.tsr} "
          f"(V = {args.wind} m/s, Omega = {float(omega):.4f} rad/s), max chord {c_max0:.3f} m")
    print(f"gradient check at start (CP and CT wrt the {2 * args.K} control points): "
          f"max relative |AD - FD| = {grad_rel_err:.2e}")

    # augmented Lagrangian for g_i <= 0 (thrust, chord), adam on the inner problem
    rho = 200.0

    def constraints(ct, cmax):
        return jnp.stack([ct / ct_max - 1.0, cmax / c_max0 - 1.0])

    def objective(params, lam):
        cp, ct, cmax = perf(params)
        g = constraints(ct, cmax)
        al = jnp.sum(jnp.maximum(lam + rho * g, 0.0) ** 2 - lam**2) / (2.0 * rho)
        return -cp / float(cp0) + al, (cp, ct, cmax)

    vg = jax.jit(jax.value_and_grad(objective, has_aux=True))
    opt = optax.adam(args.lr)
    params = zero
    state = opt.init(params)
    lam = jnp.zeros(2)
    hist = []
    best = None
    tol = 1e-5  # feasibility tolerance on the relative constraints
    for it in range(args.iters):
        (f, (cp, ct, cmax)), g = vg(params, lam)
        gc = np.asarray(constraints(ct, cmax))
        feasible = bool(np.all(gc <= tol))
        hist.append({"iter": it, "objective": float(f), "cp": float(cp), "ct": float(ct),
                     "max_chord_m": float(cmax), "feasible": feasible,
                     "multipliers": np.asarray(lam).tolist()})
        if feasible and (best is None or float(cp) > best[0]):
            best = (float(cp), float(ct), float(cmax), jax.tree.map(np.asarray, params))
        if it % 10 == 0 or it == args.iters - 1:
            print(f"  iter {it:4d}: CP = {float(cp):.5f}  CT = {float(ct):.5f}  max c = {float(cmax):.3f} m"
                  f"  lambda = {np.round(np.asarray(lam), 3).tolist()}{'' if feasible else '  (infeasible)'}")
        upd, state = opt.update(g, state, params)
        params = optax.apply_updates(params, upd)
        params = {"chord": jnp.clip(params["chord"], -0.3, 0.3),
                  "twist": jnp.clip(params["twist"], -3.0, 3.0)}
        if (it + 1) % 10 == 0:
            lam = jnp.maximum(lam + rho * jnp.asarray(gc), 0.0)
    cp_b, ct_b, cmax_b, p_b = best
    gain = cp_b / float(cp0) - 1
    pf_b = design(jax.tree.map(jnp.asarray, p_b))
    print(f"best feasible design: CP = {cp_b:.5f} ({100 * gain:+.2f} % vs baseline), CT = {ct_b:.5f} "
          f"(limit {ct_max:.5f}), max chord {cmax_b:.3f} m")
    print(f"  chord control points p = {np.round(p_b['chord'], 4).tolist()}, "
          f"twist control points q = {np.round(p_b['twist'], 3).tolist()} deg")
    out = {
        "tsr": args.tsr, "wind_speed_m_s": args.wind, "rotor_speed_rad_s": float(omega),
        "K": args.K, "iterations": args.iters, "optimizer": f"optax.adam({args.lr})",
        "baseline": {"cp": float(cp0), "ct": float(ct0), "max_chord_m": c_max0},
        "ct_max": ct_max,
        "design": {"cp": cp_b, "ct": ct_b, "max_chord_m": cmax_b,
                   "chord_params": p_b["chord"].tolist(), "twist_params_deg": p_b["twist"].tolist(),
                   "chord_m": np.asarray(pf_b.chord).tolist(),
                   "twist_deg": (np.asarray(pf_b.twist) / DEG).tolist()},
        "cp_gain_rel": gain,
        "gradient_check_rel_err": grad_rel_err,
        "time_simulation_check": time_check(tb, pf_b, args.wind, float(omega), args.sim_duration),
        "history": hist,
        "wall_s": time.perf_counter() - t0,
    }
    print(f"(wall {out['wall_s']:.1f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
