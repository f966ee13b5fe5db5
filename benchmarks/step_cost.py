"""XLA's view of one right-hand side and one RK4 step of case 2.0: cost analysis and op counts.

    python benchmarks/step_cost.py [--dtype float64] [--batch 32] [--rigid] [--json FILE]

For the right-hand side without outputs (``rates(..., outputs=False)``, what RK4 stages 2–4
evaluate), the one with outputs (stage 1) and one RK4 step (:func:`harpy_jax.sim.model.step`),
each compiled for one case and ``vmap``-ed over ``--batch`` cases, prints XLA's
``compiled.cost_analysis()`` (flops, transcendentals, bytes accessed) and counts the optimized
HLO's instructions by kind, with the number of elements each produces: the transcendental ones
(sine, cosine, tan, atan2, exponential, log, power, sqrt, rsqrt, cbrt, erf, tanh, ...) per
evaluation and per section (120 points for 3 blades × 40 sections), and the number of fusions
(each one kernel call on the CPU). Element counts are those of the instructions' own shapes
(an op fused into a loop of a larger shape may be evaluated more often than this). The step's
counts include the stage scan's body once (it runs three times per step).
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TRANSCENDENTAL = ("sine", "cosine", "tan", "atan2", "exponential", "exponential-minus-one", "log",
                  "log-plus-one", "power", "sqrt", "rsqrt", "cbrt", "erf", "tanh", "logistic")
_INSTR = re.compile(r"^\s*(?:ROOT\s+)?%?[\w.\-]+\s*=\s*([a-z]\w*)\[([\d,]*)\][^ ]*\s+([a-z][\w\-]*)\(")


def hlo_counts(text: str) -> dict:
    """Instruction counts and element counts per opcode of an optimized HLO module's text."""
    n = collections.Counter()
    elems = collections.Counter()
    for line in text.splitlines():
        m = _INSTR.match(line)
        if not m:
            continue
        _, dims, op = m.groups()
        size = 1
        for d in dims.split(","):
            if d:
                size *= int(d)
        n[op] += 1
        elems[op] += size
    return {"instructions": dict(n), "elements": dict(elems)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dtype", default="float64")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--rigid", action="store_true")
    p.add_argument("--dump", default=None, help="write the optimized HLO texts to this folder")
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", a.dtype == "float64")
    import jax.numpy as jnp

    from _case_2_0 import case_2_0
    from harpy_jax.sim import model as sm

    turbine, model, op, state = case_2_0(flexible=not a.rigid)
    n_points = int(turbine.rotor.n_blades) * int(turbine.planform.span.shape[0])

    def rhs(s):
        return sm.rates(model, s, op, outputs=False)

    def rhs_out(s):
        return sm.rates(model, s, op)

    def step(s):
        return sm.step(model, s, op)

    def batched(s):
        off = jnp.arange(a.batch, dtype=state.azimuth.dtype) * 1e-6

        def leaf(x):
            x = jnp.asarray(x)
            b = jnp.broadcast_to(x, (a.batch,) + x.shape)
            if jnp.issubdtype(x.dtype, jnp.floating):
                b = b + off.reshape((-1,) + (1,) * x.ndim).astype(x.dtype)
            return b

        return jax.tree_util.tree_map(leaf, s)

    res = {"dtype": a.dtype, "batch": a.batch, "flexible": not a.rigid, "points": n_points}
    for name, fn in (("rhs", rhs), ("rhs_outputs", rhs_out), ("step", step)):
        for b in (0, a.batch) if a.batch else (0,):
            f = jax.vmap(fn) if b else fn
            arg = batched(state) if b else state
            comp = jax.jit(f).lower(arg).compile()
            cost = comp.cost_analysis()
            cost = cost[0] if isinstance(cost, (list, tuple)) else cost
            text = comp.as_text()
            cnt = hlo_counts(text)
            n_case = max(b, 1)
            tr = {k: cnt["elements"].get(k, 0) / n_case for k in TRANSCENDENTAL if cnt["elements"].get(k)}
            key = f"{name}_b{b}"
            res[key] = {
                "flops_per_case": cost.get("flops", 0.0) / n_case,
                "transcendentals_per_case": cost.get("transcendentals", 0.0) / n_case,
                "bytes_accessed_per_case": cost.get("bytes accessed", 0.0) / n_case,
                "fusions": cnt["instructions"].get("fusion", 0),
                "transcendental_elements_per_case": tr,
                "transcendental_per_point": {k: v / n_points for k, v in tr.items()},
                "transcendental_instructions": {k: cnt["instructions"][k] for k in TRANSCENDENTAL
                                                if cnt["instructions"].get(k)},
            }
            if a.dump:
                Path(a.dump).mkdir(parents=True, exist_ok=True)
                (Path(a.dump) / f"{key}.hlo.txt").write_text(text)
            r = res[key]
            print(f"{key:16s} flops {r['flops_per_case']:10.0f}  transc {r['transcendentals_per_case']:8.0f}  "
                  f"bytes {r['bytes_accessed_per_case']:10.0f}  fusions {r['fusions']:4d}", flush=True)
            print("   per point: " + ", ".join(f"{k} {v:.2f}" for k, v in r["transcendental_per_point"].items()),
                  flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
