"""Process CPU time per step of case 2.0 end to end (the steadier figure on a shared machine).

    python benchmarks/step_cpu.py [--dtype float64|float32] [--steps 500] [--chunks 3] [--batch 8] [--json FILE]

Case 2.0 (flexible DTU 10 MW with torsion, 40 sections, dt 0.02 s) through
:func:`harpy_jax.sim.simulate.run` from the steady initial state: one case (``--chunks`` calls of
``--steps`` steps) and ``--batch`` cases at 6–10 m/s ``vmap``-ed (one call of ``--steps``), after
compilation, fastest of 3 repetitions, in µs of *process CPU time* per (case-)step and as the
real-time factor per core. Run it with ``taskset -c N`` to keep it on one core, and alternate
two checkouts (``PYTHONPATH=...``) back to back for an A/B (benchmarks/results/README.md, speed3).
Wall-clock figures with the acceptance commands are ``benchmarks/speed.py``'s.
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
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--chunks", type=int, default=3)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", a.dtype == "float64")
    import equinox as eqx
    import jax.numpy as jnp

    from _case_2_0 import case_2_0
    from harpy_jax.sim.model import initial_state
    from harpy_jax.sim.simulate import run

    turbine, model, op, s0 = case_2_0(duration=a.steps * a.chunks * 0.02)
    n = a.steps

    def advance(m, s, o):
        s2, outs, _ = run(m, s, o, n)
        return s2, outs["aero_power"][-1]

    adv = eqx.filter_jit(advance)
    jax.block_until_ready(adv(model, s0, op))
    speeds = jnp.linspace(6.0, 10.0, a.batch).astype(op.wind.speed.dtype)
    ops = jax.vmap(lambda u: eqx.tree_at(lambda o: o.wind.speed, op, u))(speeds)
    bs0 = eqx.filter_jit(jax.vmap(initial_state, in_axes=(None, 0)))(model, ops)
    badv = eqx.filter_jit(jax.vmap(advance, in_axes=(None, 0, 0)))
    jax.block_until_ready(badv(model, bs0, ops))
    one = per_case = float("inf")
    for _ in range(3):
        s, t = s0, time.process_time()
        for _ in range(a.chunks):
            s, power = adv(model, s, op)
        jax.block_until_ready(power)
        one = min(one, (time.process_time() - t) / (a.chunks * n) * 1e6)
        t = time.process_time()
        _, bpower = badv(model, bs0, ops)
        jax.block_until_ready(bpower)
        per_case = min(per_case, (time.process_time() - t) / (a.batch * n) * 1e6)
    res = {"dtype": a.dtype, "one_case_cpu_us_per_step": one, "one_case_realtime_per_core": 0.02e6 / one,
           "batch": a.batch, "batch_cpu_us_per_case_step": per_case, "batch_realtime_per_core": 0.02e6 / per_case,
           "power_W_after": float(power), "steps": a.chunks * n}
    print(json.dumps(res))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
