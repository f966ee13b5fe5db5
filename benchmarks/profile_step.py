"""Where the time of one simulator step goes: each piece of the right-hand side timed in isolation.

    python benchmarks/profile_step.py [--dtype float64] [--n 2000] [--rigid] [--batch B] [--json FILE]

Each piece (polar lookup, kinematics, wind, unsteady-BEM evaluation, structural accelerations,
the integrated loads and the structural blade-root moments, the whole right-hand side, one RK4
step) runs ``--n`` times inside one jitted ``fori_loop`` whose
carry feeds the piece's output back into its input (so XLA cannot hoist it), and the mean time per
call is reported (the fastest of ``--repeat`` runs) in µs of wall-clock and of process CPU time (after one compiling call; on a shared
machine the CPU time is the steadier figure). Thesis load case 2.0 (DTU 10 MW, 40 sections).
``--batch B`` runs each piece ``vmap``-ed over B copies of its input (the cases of a batch, as
:func:`harpy_jax.sim.simulate.batch_runner` runs them; the inputs differ by a small offset so that
nothing is shared) and reports the time per call and per case (``us_per_case``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dtype", default="float64")
    p.add_argument("--n", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--rigid", action="store_true")
    p.add_argument("--batch", type=int, default=0, help="vmap each piece over this many cases (0: one case)")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", a.dtype == "float64")
    import equinox as eqx
    import jax.numpy as jnp

    from _case_2_0 import case_2_0
    from harpy_jax.aero import polars as pl
    from harpy_jax.sim import model as sm

    turbine, model, op, state = case_2_0(flexible=not a.rigid)
    omega = op.rotor_speed(state.t)
    n = a.n

    n_case = max(a.batch, 1)

    def batched(c):
        """B copies of the carry's array leaves, each offset by a tiny multiple of its index."""
        off = jnp.arange(a.batch, dtype=state.azimuth.dtype) * 1e-6

        def leaf(x):
            x = jnp.asarray(x)
            b = jnp.broadcast_to(x, (a.batch,) + x.shape)
            return b + off.reshape((-1,) + (1,) * x.ndim).astype(x.dtype) if jnp.issubdtype(x.dtype, jnp.floating) else b

        return jax.tree_util.tree_map(leaf, c)

    def timed(name, fn, carry0):
        """fn(carry) -> carry, run n times in a fori_loop (vmapped over the batch with --batch)."""
        body = jax.vmap(fn) if a.batch else fn
        if a.batch:
            carry0 = batched(carry0)

        @eqx.filter_jit
        def loop(c):
            return jax.lax.fori_loop(0, n, lambda i, c: body(c), c)

        jax.block_until_ready(loop(carry0))
        us = cpu_us = float("inf")
        for _ in range(a.repeat):  # the fastest of a few runs (the machine may be shared)
            t0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(loop(carry0))
            us = min(us, (time.perf_counter() - t0) / n * 1e6)
            cpu_us = min(cpu_us, (time.process_time() - c0) / n * 1e6)
        per_case = f"  {us / n_case:8.2f} µs per case" if a.batch else ""
        print(f"{name:28s} {us:9.1f} µs wall {cpu_us:9.1f} µs cpu{per_case}", flush=True)
        return {"wall_us": us, "cpu_us": cpu_us, "us_per_case": us / n_case}

    eps = jnp.asarray(1e-9, state.azimuth.dtype)
    _, _, kin0, ev0 = sm.aero_of(model, state, op)
    res = {}

    def f_lookup(alpha):
        v = pl.lookup(model.polars, alpha)
        return alpha + eps * (v.cl + v.cd + v.f_st + v.cl_inv + v.cl_fs)

    res["polar_lookup"] = timed("polar lookup (6 tables)", f_lookup, ev0.alpha)

    def f_kin(s):
        kin = sm.kinematics_of(model, s, omega)
        tot = jnp.sum(kin.v4[..., 0]) + jnp.sum(kin.x0[..., 1]) + jnp.sum(kin.a34) + jnp.sum(kin.a23)
        return eqx.tree_at(lambda x: (x.azimuth, x.q, x.qd), s,
                           (s.azimuth + eps * tot, s.q + eps * tot, s.qd + eps * tot))

    res["kinematics"] = timed("kinematics", f_kin, state)

    def f_wind(s):
        u0 = op.wind.velocity(kin0.x0, s.t)
        return eqx.tree_at(lambda x: x.t, s, s.t + eps * jnp.sum(u0[..., 1]))

    res["wind"] = timed("wind", f_wind, state)

    def f_aero(s):
        _, _, _, ev = sm.aero_of(model, s, op)
        tot = jnp.sum(ev.f4[..., 1]) + jnp.sum(ev.w_qs3) + jnp.sum(ev.alpha)
        return eqx.tree_at(lambda x: (x.azimuth, x.q, x.qd, x.stall), s,
                           (s.azimuth + eps * tot, s.q + eps * tot, s.qd + eps * tot, s.stall + eps * tot))

    res["aero_of"] = timed("aero_of (kin+wind+evaluate)", f_aero, state)

    if model.n_dof:
        def f_acc(c):
            s, f4 = c
            qdd = model.kinematics.accelerations(s.q, s.qd, omega, jnp.zeros_like(omega), s.azimuth, f4)
            return eqx.tree_at(lambda x: x.qd, s, s.qd + eps * qdd), f4 + eps * qdd[0]

        res["accelerations"] = timed("structure accelerations", f_acc, (state, ev0.f4))

    def f_stall(c):
        f_s, alpha, v_rel = c
        d = model.bem.stall.rhs(f_s, alpha, v_rel, turbine.planform.chord, model.polars)
        return f_s + eps * d, alpha + eps * d, v_rel + eps * d

    res["stall_rhs"] = timed("stall rhs", f_stall, (state.stall, ev0.alpha, ev0.v_rel))

    def f_inflow(c):
        s, w_qs3, a_ind = c
        d = model.bem.inflow.rhs(s.inflow, w_qs3, a_ind, kin0.r_plane, turbine.rotor.tip_radius,
                                 op.wind.hub_speed(s.t), azimuth=kin0.azimuth_b)
        dw = jax.tree_util.tree_leaves(d)[-1]
        return (eqx.tree_at(lambda x: x.inflow, s, sm._axpy(eps, d, s.inflow)), w_qs3 + eps * dw,
                a_ind + eps * dw[..., 0])

    res["inflow_rhs"] = timed("inflow rhs", f_inflow, (state, ev0.w_qs3, ev0.a))

    def f_loads(c):
        k, e = c
        loads = sm.rotor_loads(model, k, e, omega)
        tot = sum(jnp.sum(v) for v in loads.values())
        return k, eqx.tree_at(lambda x: x.f4, e, e.f4 + eps * tot)

    res["rotor_loads"] = timed("rotor loads (outputs)", f_loads, (kin0, ev0))

    loads0 = sm.rotor_loads(model, kin0, ev0, omega)

    def f_root(s):
        mom = sm.blade_root_moments(model, s, loads0, omega, jnp.zeros_like(omega), s.qd)
        tot = jnp.sum(mom["root_mx"]) + jnp.sum(mom["root_my"])
        return eqx.tree_at(lambda x: (x.azimuth, x.q, x.qd), s,
                           (s.azimuth + eps * tot, s.q + eps * tot, s.qd + eps * tot))

    res["blade_root_moments"] = timed("blade-root moments (outputs)", f_root, state)

    def f_rates_d(s):
        d, _, _ = sm.rates(model, s, op)
        return sm._axpy(eps, d, s)

    res["rates_derivative_only"] = timed("rates, derivative only", f_rates_d, state)

    def f_rates(s):
        d, out, span = sm.rates(model, s, op)
        extra = sum(jnp.sum(v) for v in out.values()) + sum(jnp.sum(v) for v in span.values())
        return eqx.tree_at(lambda x: x.t, sm._axpy(eps, d, s), s.t + eps * extra)

    res["rates"] = timed("rates with outputs", f_rates, state)

    def f_step(s):
        return sm.step(model, s, op)[0]

    res["step"] = timed("RK4 step", f_step, state)
    res["dtype"] = a.dtype
    res["flexible"] = not a.rigid
    res["batch"] = a.batch
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
