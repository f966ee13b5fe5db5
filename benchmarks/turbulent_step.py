"""What a turbulent box costs per simulator step: the wind alone, and the full step, turbulent vs steady.

    python benchmarks/turbulent_step.py [--json FILE] [--n 500] [--repeat 3] [--quick]

Thesis load case 2.0 (flexible DTU 10 MW, 40 sections × 3 blades = 120 points, float64 model),
with its steady power-law shear (α = 0.2) or with a :class:`harpy_jax.wind.TurbulentWind` of a
random box of nx × 32 × 32 points (dx = 8 m/s · 1000 s / nx, dy = dz = 6 m, as
experiments/002_load_case_2_1.py). Each variant runs ``--n`` times inside one jitted
``fori_loop`` (the box an argument, not a constant; the carry feeds the output back so XLA cannot
hoist it) and the fastest of ``--repeat`` runs is reported in µs per call (wall and process CPU
time) and per case (÷ batch). Variants:

* ``wind``: ``op.wind.velocity`` at the 120 section positions, nx = 8192 / 512, a float64 /
  float32 box, batch 1 / 3 (``vmap`` over boxes and positions), and the steady shear;
* ``step``: one RK4 step (``harpy_jax.sim.model.step``) with the steady shear, and with the box
  for the same nx / dtype / batch variants.

One process, one device (the 002 run splits its seeds over 2 host devices, one per core; per core
the figures here are what matters). ``--quick``: fewer variants (nx 8192 only).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=500, help="steps (calls) per timed loop")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="nx 8192 only")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import equinox as eqx
    import jax.numpy as jnp
    import numpy as np

    from _case_2_0 import case_2_0
    from harpy_jax.sim import model as sm
    from harpy_jax.wind import TurbulentWind, WindBox

    turbine, model, op, state = case_2_0()
    _, _, kin0, _ = sm.aero_of(model, state, op)
    x0 = kin0.x0  # (3, 40, 3) section positions in frame 0
    u, hub_h = 8.0, float(turbine.rotor.hub_height)
    rng = np.random.default_rng(0)
    n = a.n

    def turbulent_op(nx, dtype, batch):
        uvw = rng.standard_normal((batch, 3, nx, 32, 32)).astype(dtype)
        boxes = WindBox(uvw=jnp.asarray(uvw), dx=u * 1000.0 / nx, dy=6.0, dz=6.0)
        mk = lambda b: eqx.tree_at(lambda o: o.wind, op, TurbulentWind(  # noqa: E731
            box=b, speed=jnp.asarray(u), hub_height=jnp.asarray(hub_h), exponent=jnp.asarray(0.2)))
        return jax.vmap(mk)(boxes)  # a batch of operations (leading axis on every array leaf)

    def steady_op(batch):
        return jax.vmap(lambda _: op)(jnp.arange(batch))

    def timed(fn, args):
        """Fastest of ``repeat`` runs of ``fn`` (already jitted) in µs per loop iteration."""
        jax.block_until_ready(fn(*args))
        us = cpu = float("inf")
        for _ in range(a.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(fn(*args))
            us = min(us, (time.perf_counter() - t0) / n * 1e6)
            cpu = min(cpu, (time.process_time() - c0) / n * 1e6)
        return us, cpu

    eps = 1e-12

    @eqx.filter_jit
    def wind_loop(ops, x):
        def one(o, x):
            def body(i, c):
                x, t = c
                v = o.wind.velocity(x, t)
                return x + eps * v, t + model.dt
            return jax.lax.fori_loop(0, n, body, (x, jnp.asarray(0.0)))[0]
        return jax.vmap(one)(ops, x)

    @eqx.filter_jit
    def step_loop(model, ops, s):
        def one(o, s):
            return jax.lax.fori_loop(0, n, lambda i, s: sm.step(model, s, o)[0], s)
        return jax.vmap(one)(ops, s)

    nxs = (8192,) if a.quick else (8192, 512)
    variants = [("steady", None, None, b) for b in (1, 3)]
    variants += [("turbulent", nx, "float64", b) for nx in nxs for b in (1, 3)]
    variants += [("turbulent", nx, "float32", 1) for nx in nxs]
    res = {"wind": [], "step": []}
    for kind in ("wind", "step"):
        for wind, nx, dtype, batch in variants:
            ops = steady_op(batch) if wind == "steady" else turbulent_op(nx, dtype, batch)
            if kind == "wind":
                args = (ops, jnp.broadcast_to(x0, (batch,) + x0.shape))
                us, cpu = timed(wind_loop, args)
            else:
                s = jax.tree.map(lambda v: jnp.broadcast_to(v, (batch,) + jnp.shape(v)), state)
                us, cpu = timed(lambda o, s: step_loop(model, o, s), (ops, s))
            row = {"wind": wind, "nx": nx, "box_dtype": dtype, "batch": batch, "us_per_call": us,
                   "cpu_us_per_call": cpu, "us_per_case": us / batch}
            res[kind].append(row)
            label = "steady shear" if wind == "steady" else f"box nx={nx} {dtype}"
            print(f"{kind:5s} {label:24s} batch {batch}: {us:8.1f} µs per call, {us / batch:8.1f} "
                  f"µs per case (cpu {cpu:8.1f} µs per call)", flush=True)
            del ops
    res["n"] = n
    res["points"] = int(np.prod(x0.shape[:-1]))
    res["load_avg"] = os.getloadavg()
    res["device"] = str(jax.devices()[0]) + f"; cpu_count={os.cpu_count()}"
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
