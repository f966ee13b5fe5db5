"""Speed of the simulator: the thesis's load case 2.0 (flexible DTU 10 MW, 40 ae sections, dt 0.02 s).

    python benchmarks/speed.py [--json FILE] [--duration 600] [--batch 64] [--batch-duration 600]
                               [--dtypes float64 float32] [--rigid] [--devices N] [--integrator rk4|newmark]
                               [--all-dofs] [--no-ynn] [--no-torsion]

Writes ``{"case_2_0": {"simulated_s", "wall_s", "realtime_factor", "compile_s", "dtype"},
"batch_64": {..., "aggregate_realtime_factor"}}`` per dtype (``"float32": {...}`` nested when
more than one dtype is asked for). ``compile_s`` covers tracing and compiling the steady
initialisation and one chunk of the scan; ``wall_s`` the run after compilation. The batch runs
``--batch`` cases at wind speeds spread over 6–10 m/s, ``vmap``-ed in one call
(:func:`harpy_jax.sim.simulate.batch_runner`); ``--devices N`` splits it over N host devices (one
part per core; the single case runs on one device either way). Each dtype runs in its own process
(JAX's float64 switch and the host-device count are global). The JSON records the device.
``--integrator newmark`` times the implicit Newmark-β step (:mod:`harpy_jax.sim.newmark`) instead
of RK4, ``--all-dofs`` keeps the stiff DOFs active (only sensible with Newmark); ``"us_per_step"``
in the JSON is the wall time per step. ``--no-ynn`` turns XLA's CPU YNNPACK fusions off
(:func:`harpy_jax.sim.simulate.no_ynn_fusions`), which speeds up the vmapped batch; importing
harpy_jax already does it on jaxlib 0.10 unless HARPY_KEEP_YNN is set (the JSON records the state).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _one(dtype: str, duration: float, batch: int, batch_duration: float, rigid: bool, chunk: int,
         devices: int = 1, integrator: str = "rk4", all_dofs: bool = False, no_ynn: bool = False,
         no_torsion: bool = False) -> dict:
    if no_ynn:
        from harpy_jax.sim.simulate import no_ynn_fusions

        no_ynn_fusions()  # before JAX's backend starts
    import jax

    jax.config.update("jax_enable_x64", dtype == "float64")
    if devices > 1:
        from harpy_jax.sim.simulate import host_devices

        host_devices(devices)  # before the first computation
    import equinox as eqx
    import jax.numpy as jnp

    import harpy_jax as hj
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.model import initial_state
    from harpy_jax.sim.simulate import batch_runner, build, run

    turbine = hj.load_turbine("dtu_10mw")
    case = thesis_case("2.0", duration=duration, flexible=not rigid, integrator=integrator,
                       lock_stiff_dofs=not all_dofs, torsion=False if no_torsion else None)
    model, op = build(turbine, case)
    n_sec = int(turbine.planform.span.shape[0])
    n_total = case.n_steps
    chunk = min(chunk, n_total)

    @eqx.filter_jit
    def init(model, op):
        return initial_state(model, op)

    @eqx.filter_jit
    def advance(model, state, op):
        s, outs, _ = run(model, state, op, chunk)
        return s, outs["aero_power"]

    t0 = time.perf_counter()
    s = init(model, op)
    jax.block_until_ready(s)
    s1, p = advance(model, s, op)
    jax.block_until_ready(p)
    compile_s = time.perf_counter() - t0  # includes one chunk's run (subtracted below)
    t1 = time.perf_counter()
    s1, p = advance(model, s, op)
    jax.block_until_ready(p)
    chunk_s = time.perf_counter() - t1
    compile_s -= chunk_s
    n_chunks = -(-n_total // chunk)
    t2 = time.perf_counter()
    st = s
    for _ in range(n_chunks):
        st, p = advance(model, st, op)
    jax.block_until_ready(p)
    wall = time.perf_counter() - t2
    simulated = n_chunks * chunk * case.dt
    out = {"case_2_0": {"simulated_s": simulated, "wall_s": wall, "realtime_factor": simulated / wall,
                        "compile_s": compile_s, "dtype": dtype, "n_sections": n_sec,
                        "flexible": not rigid, "torsion": model.torsion is not None,
                        "final_power_W": float(p[-1]), "integrator": integrator,
                        "all_dofs_active": all_dofs, "us_per_step": 1e6 * wall / (n_chunks * chunk)}}
    if batch:
        speeds = jnp.linspace(6.0, 10.0, batch).astype(op.wind.speed.dtype)
        ops = jax.vmap(lambda u: eqx.tree_at(lambda o: o.wind.speed, op, u))(speeds)
        n_b = max(1, int(round(batch_duration / case.dt / chunk)))

        def one_init(model, o):
            return initial_state(model, o)

        def one_advance(model, s, o):
            s2, outs, _ = run(model, s, o, chunk)
            return s2, outs["aero_power"][-1]

        binit = batch_runner(one_init, devices=devices)
        badvance = batch_runner(one_advance, devices=devices)

        t0 = time.perf_counter()
        bs = binit(model, ops)
        bs2, bp = badvance(model, bs, ops)
        jax.block_until_ready(bp)
        bcompile = time.perf_counter() - t0
        t1 = time.perf_counter()
        for _ in range(n_b):
            bs, bp = badvance(model, bs, ops)
        jax.block_until_ready(bp)
        bwall = time.perf_counter() - t1
        bsim = n_b * chunk * case.dt
        out[f"batch_{batch}"] = {"simulated_s": bsim, "wall_s": bwall, "realtime_factor": bsim / bwall,
                                 "aggregate_realtime_factor": batch * bsim / bwall,
                                 "compile_s": bcompile - bwall / n_b, "dtype": dtype, "batch": batch,
                                 "devices": devices,
                                 "all_finite": bool(jnp.all(jnp.isfinite(bp)))}
    out["no_ynn_fusions"] = "xla_cpu_experimental_ynn_fusion_type" in os.environ.get("XLA_FLAGS", "")  # harpy_jax sets it on import (jaxlib 0.10)
    out["device"] = str(jax.devices()[0]) + f" ({jax.devices()[0].platform}); cpu_count={os.cpu_count()}"
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None)
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--batch-duration", type=float, default=600.0)
    p.add_argument("--dtypes", nargs="+", default=["float64", "float32"])
    p.add_argument("--rigid", action="store_true", help="the rigid turbine instead of case 2.0's flexible one")
    p.add_argument("--chunk", type=int, default=500, help="steps per compiled scan call")
    p.add_argument("--devices", type=int, default=1,
                   help="split the batch over this many host devices (cores); 1: one vmapped computation")
    p.add_argument("--integrator", choices=("rk4", "newmark"), default="rk4", help="time integrator")
    p.add_argument("--all-dofs", action="store_true", help="keep the stiff DOFs active (with --integrator newmark)")
    p.add_argument("--no-ynn", action="store_true",
                   help="XLA's CPU YNNPACK fusions off (harpy_jax.sim.simulate.no_ynn_fusions; faster batches)")
    p.add_argument("--no-torsion", action="store_true",
                   help="case 2.0 without the blade torsion (on by default with the flexible structure)")
    p.add_argument("--_child", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a._child:
        res = _one(a._child, a.duration, a.batch, a.batch_duration, a.rigid, a.chunk, a.devices, a.integrator,
                   a.all_dofs, a.no_ynn, a.no_torsion)
        print("RESULT " + json.dumps(res))
        return 0
    results = {}
    for dt in a.dtypes:
        cmd = [sys.executable, __file__, "--_child", dt, "--duration", str(a.duration), "--batch", str(a.batch),
               "--batch-duration", str(a.batch_duration), "--chunk", str(a.chunk), "--devices", str(a.devices),
               "--integrator", a.integrator]
        cmd += (["--rigid"] if a.rigid else []) + (["--all-dofs"] if a.all_dofs else []) + (["--no-ynn"] if a.no_ynn else [])
        cmd += ["--no-torsion"] if a.no_torsion else []
        proc = subprocess.run(cmd, capture_output=True, text=True)
        line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
        if proc.returncode or not line:
            results[dt] = {"error": proc.stderr[-2000:]}
            continue
        results[dt] = json.loads(line[-1][7:])
        print(dt, json.dumps(results[dt], indent=1), flush=True)
        if a.json:  # what is measured so far
            Path(a.json).write_text(json.dumps(results, indent=2) + "\n")
    out = results[a.dtypes[0]] if len(a.dtypes) == 1 else {**results[a.dtypes[0]], **{d: results[d] for d in a.dtypes[1:]}}
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
