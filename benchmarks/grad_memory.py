"""Value-and-gradient vs forward: wall time and peak memory of a long closed-loop turbulent run
(issue 7 acceptance: 600 s, dt = 0.02 s, flexible, closed loop, turbulent, within 4 GB and at most
5 × the forward time).

    python benchmarks/grad_memory.py [--json FILE] [--duration 600] [--sections 40] [--rigid]
                                     [--checkpoint segments] [--segment 0] [--modes fwd,vg]
                                     [--no-remat] [--grad-mode reverse|forward] [--params 2]
                                     [--crossover 1,2,4,8]

Each measurement runs in its own child process (so that its peak RSS, ``ru_maxrss``, is its own):
``fwd`` evaluates the objective's terms (the reduced channels of one 600 s run, DELs included),
``vg`` their value and gradient with respect to the pitch controller's K_P and K_I (the tuning
engine's value-and-gradient, time loop checkpointed by ``--checkpoint``; each RK4 stage
recomputed in the backward pass, the plant's ``remat_stages``, unless ``--no-remat``), by
``--grad-mode`` (:func:`harpy_jax.tune.gradient.value_and_grad`: "reverse", or "forward" — one jvp
per parameter, vmapped, nothing stored). ``--params k`` (1–8) differentiates with respect to the
first k of K_P, K_I, 1/K₁, 1/K₂ (pitch), K_P, K_I (torque), chord scale, twist offset instead (the
forward-mode / reverse-mode crossover; ``--crossover 1,2,4,8`` runs the forward, reverse mode on
the largest k and forward mode on each k, and reports each run over the forward). Both are compiled
ahead of time (``jit(...).lower(...).compile()``), so ``run_s`` is the run alone and
``compile_s`` the compile; peak RSS covers both (XLA's compiler included).

The case: DTU 10 MW, the ae file's 40 sections, flexible (the generated structure), the
appendix-D controller on the free rotor, one Mann box at 16 m/s (IEC class B, I_ref = 0.14, 16 ×
16 points over 1.1 D), shear 0.2.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# the parameters of --params k (the first k; dotted paths into the Plant)
PARAMS = ("controller.pitch_kp", "controller.pitch_ki", "controller.inv_k1", "controller.inv_k2",
          "controller.torque_kp", "controller.torque_ki", "design.chord_scale", "design.twist_offset")


def _get(plant, name):
    obj = plant
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def child(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    import equinox as eqx

    sys.path.insert(0, str(REPO))
    import harpy_jax as hj
    from harpy_jax.sim.simulate import build, with_sections
    from harpy_jax.tune import Plant, evaluate_terms, filter_spec
    from harpy_jax.tune.cases import appendix_d_controller, turbulent_cases
    from harpy_jax.tune.gradient import value_and_grad

    tb = hj.load_turbine("dtu_10mw")
    if args.sections and args.sections != int(tb.planform.span.shape[0]):
        tb = with_sections(tb, args.sections)
    case = hj.thesis_case("1.4", duration=args.duration, dt=args.dt, flexible=not args.rigid,
                          rotor_speed=float(tb.controller.rated_rotor_speed))
    model, _ = build(tb, case)
    plant = Plant.make(model, appendix_d_controller(tb), remat_stages=not args.no_remat)
    cases = turbulent_cases(tb, [16.0], [7], duration=args.duration, dt=args.dt, spinup=10.0, ny=16, nz=16,
                            checkpoint=args.checkpoint, segment=args.segment or None)
    names = PARAMS[:args.params]
    params, static = eqx.partition(plant, filter_spec(plant, lambda p: tuple(_get(p, n) for n in names)))

    def terms(p, c):
        return evaluate_terms(eqx.combine(p, static), c)

    def scalar(p, c):
        t = terms(p, c)
        return t["root_My_DEL_Nm"] / 1e6 + t["tower_fa_DEL_Nm"] / 1e7 + 100.0 * t["speed_penalty"]

    fn = jax.jit(terms) if args.child == "fwd" else jax.jit(value_and_grad(scalar, args.grad_mode))
    t0 = time.perf_counter()
    compiled = fn.lower(params, cases).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled(params, cases))
    run_s = time.perf_counter() - t0
    leaves = [float(x) for x in jax.tree_util.tree_leaves(out)]
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB -> MiB (Linux)
    res = {"mode": args.child, "compile_s": compile_s, "run_s": run_s, "peak_rss_MiB": rss,
           "finite": all(map(lambda v: v == v and abs(v) != float("inf"), leaves)),
           "n_steps": cases.n_steps, "checkpoint": args.checkpoint, "values": leaves}
    if args.child == "vg":
        res.update(grad_mode=args.grad_mode, params=list(names))
    print("RESULT " + json.dumps(res), flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", default=None)
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--dt", type=float, default=0.02)
    p.add_argument("--sections", type=int, default=40)
    p.add_argument("--rigid", action="store_true")
    p.add_argument("--checkpoint", default="segments", choices=("none", "segments", "recursive"))
    p.add_argument("--segment", type=int, default=0)
    p.add_argument("--modes", default="fwd,vg")
    p.add_argument("--no-remat", action="store_true", help="store the RK4 stages' intermediates (remat_stages=False)")
    p.add_argument("--grad-mode", default="reverse", choices=("reverse", "forward"),
                   help="value and gradient by reverse mode or by forward mode (harpy_jax.tune.gradient)")
    p.add_argument("--params", type=int, default=2, choices=range(1, len(PARAMS) + 1),
                   help="differentiate w.r.t. the first k of PARAMS (default 2: pitch K_P, K_I)")
    p.add_argument("--crossover", default=None,
                   help="k1,k2,...: the forward, reverse mode on max(k) parameters and forward mode on each k")
    p.add_argument("--child", default=None, choices=("fwd", "vg"))
    args = p.parse_args(argv)
    if args.child:
        child(args)
        return 0
    results = {}
    # (key, child, grad mode, params): the forward and value-and-gradient, or the crossover's runs
    if args.crossover:
        ks = [int(k) for k in args.crossover.split(",")]
        runs = [("fwd", "fwd", args.grad_mode, args.params), ("vg_reverse", "vg", "reverse", max(ks))]
        runs += [(f"vg_forward_k{k}", "vg", "forward", k) for k in ks]
    else:
        runs = [(m, m, args.grad_mode, args.params) for m in args.modes.split(",")]
    for key, mode, grad_mode, n_params in runs:
        cmd = [sys.executable, __file__, "--child", mode, "--duration", str(args.duration), "--dt", str(args.dt),
               "--sections", str(args.sections), "--checkpoint", args.checkpoint, "--segment", str(args.segment),
               "--grad-mode", grad_mode, "--params", str(n_params)]
        if args.rigid:
            cmd.append("--rigid")
        if args.no_remat:
            cmd.append("--no-remat")
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
        line = [s for s in proc.stdout.splitlines() if s.startswith("RESULT ")]
        if proc.returncode or not line:
            print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
            results[key] = {"error": f"exit {proc.returncode}"}
            continue
        results[key] = json.loads(line[0][7:])
        results[key]["process_wall_s"] = time.perf_counter() - t0
        print(key, {k: v for k, v in results[key].items() if k != "values"}, flush=True)
    fwd_s = results.get("fwd", {}).get("run_s")
    if fwd_s and "run_s" in results.get("vg", {}):
        results["vg_over_fwd"] = results["vg"]["run_s"] / fwd_s
        results["vg_peak_rss_GB"] = results["vg"]["peak_rss_MiB"] / 1024.0
        results["within_4GB"] = results["vg_peak_rss_GB"] <= 4.0
        results["within_5x"] = results["vg_over_fwd"] <= 5.0
    if fwd_s and args.crossover:
        results["crossover"] = {k: {"over_fwd": r["run_s"] / fwd_s, "compile_s": r["compile_s"],
                                    "peak_rss_GB": r["peak_rss_MiB"] / 1024.0, "params": len(r["params"])}
                                for k, r in results.items() if k.startswith("vg_") and "run_s" in r}
    results["config"] = {"duration_s": args.duration, "dt": args.dt, "sections": args.sections,
                         "flexible": not args.rigid, "closed_loop": True, "turbulent": True,
                         "checkpoint": args.checkpoint, "segment": args.segment or "sqrt(n)",
                         "remat_stages": not args.no_remat, "grad_mode": args.grad_mode,
                         "params": list(PARAMS[:args.params]), "crossover": args.crossover,
                         "load_avg_1min": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    print(json.dumps({k: v for k, v in results.items() if k != "fwd" and not k.startswith("vg")}, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
