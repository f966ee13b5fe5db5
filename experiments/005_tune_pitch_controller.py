"""Experiment 005: tuning the pitch controller with gradients through the simulation (issue 7).

    python experiments/005_tune_pitch_controller.py [--json FILE] [--plot PNG] [--duration 60]
        [--iters 60] [--batch 1] [--lr 0.2] [--param log] [--schedule cosine] [--final-lr 0.1]
        [--eval-every 2] [--vr none|sag|saga] [--average 0] [--optimizer adam|sgd] [--nm-step 0 0.3]
        [--nm-budget 168] [--nm-cache FILE] [--result last|best] [--sections 9] [--rigid] [--train 8]
        [--heldout 8] [--scan RESULT_JSON] [--gradient auto|forward|reverse]

The DTU 10 MW in turbulent wind (Mann boxes, IEC class B, I_ref = 0.14, shear 0.2) at mean wind
speeds 14, 16 and 18 m/s (seed i at speeds[i mod 3]), ``--train`` training seeds and ``--heldout``
held-out seeds, the free rotor closed by the appendix-D controller
(:func:`harpy_jax.tune.cases.appendix_d_controller`: the DTU-Basic K_P, K_I, KK1, KK2 tuned by
HAWCStab2 per appendix D). Tuned: pitch K_P, K_I and the schedule's 1/K₁ ("pitch" group) and the
torque K_P ("torque" group), each relative to its start, adam per group (``optax.partition``),
bounds [0.2, 5] (relative) by projection.

Objective (each term divided by its value for the appendix-D gains on the training seeds):

    J = DEL(root M_y (flapwise: root_mx), m = 10) + DEL(tower-base fore-aft, m = 4) + speed penalty mean((Ω − Ω_r)/Ω_r)²
    subject to  energy ≥ 99.5 % of the baseline's (quadratic penalty, ρ = 1e4 on the relative
    violation)

Gradient method (:func:`harpy_jax.tune.optimize.tune`): adam on log(p / p₀) (``--param log``: a
step is a factor, so 1/K₁ × 0.3 takes as few steps as K_P × 1.7), its rate ``--lr`` decayed by a
cosine to ``--final-lr`` × ``--lr``, ``--batch`` training seeds drawn per iteration (default 1: 8 ×
the steps of the full batch for the same simulations; the batch's energy scaled to the training
set's), ``--iters`` iterations; each value-and-gradient by ``--gradient`` (:mod:`harpy_jax.tune.gradient`; default "auto",
which is reverse mode for the 4 gains: forward mode gives the same values and gradients to 1e-12
but took 1.0–1.14 s per value and gradient against reverse mode's 0.75 s on this scaled case,
experiments/results/README.md). The deterministic objective on all training seeds is a *monitor*
(values only, every ``--eval-every`` iterations and at the last): it tells when the method reached
the Nelder–Mead best, but the method does not use it, and its simulations are counted apart
(``*_with_monitor``). The result (``--result``) is the last iterate (default: the method's own, at
the budget fixed in advance by ``--iters`` and ``--batch``; the monitor only reports its training
objective) or ``best``, the best monitored iterate (a choice that needs the monitor's
simulations). With ``--batch 0`` (all seeds) the method's own value is the full objective and
there is no monitor. ``--vr saga`` / ``sag``: variance
reduction over the training seeds (:mod:`harpy_jax.tune.optimize`: a table of every seed's terms
and gradient contribution, one seed simulated per iteration, the first pass over the seeds
counted; the direction SAGA's or SAG's, fed to ``--optimizer``); ``--average``: an EMA of the
iterates (decay), the monitor and the result then the average's.

Gradient-free: Nelder–Mead (scipy) on the same relative parameters and the full training
objective (deterministic), ``--nm-budget`` simulations or the gradient method's total if that is
more (the default 168 is the budget of the earlier full-batch run, 2.8 × the gradient method's 61:
more than the issue's "same number", which makes the target harder, not easier), one run
per ``--nm-step`` (initial simplex x₀ + step eᵢ; 0: scipy's default 5 %), the best of them the
target. One simulation = one seed run (a value-and-gradient on b seeds counts b).
Two comparisons are reported (``matching``). The issue's protocol, ``simulations.equal_budget``:
each Nelder–Mead run given the gradient method's number of simulations (its whole evaluations
within that budget; the first evaluations of the longer run are that run, since scipy's
Nelder–Mead evaluates the same points whatever ``maxfev`` is), the best of the runs the target,
and ``gradient_to_match`` / the target run's simulations against 1/5
(``acceptance.gradient_within_fifth_equal_budget``). The harder one, the top-level figures:
the target is the best over Nelder–Mead's whole ``--nm-budget``.
``--nm-cache FILE`` reuses the Nelder–Mead runs of an earlier call when every setting they
depend on (durations, sections, boxes, seeds, budget, steps) and the baseline's training terms
(a fingerprint of the simulator) are equal; the JSON's ``config.nm_cached`` says whether it did.
``gradient_to_match``: the method's simulations up to and including the first monitored iterate
whose full training objective is ≤ the Nelder–Mead best (an upper bound: iterates between
monitors are not seen; the monitor tells when). Without the monitor: ``final_iterate`` (the
method's total) and ``acceptance.final_iterate_within_fifth`` (its last iterate ≤ the Nelder–Mead
best and its total ≤ 1/5 of Nelder–Mead's). Reported on the held-out seeds, term by term, for the baseline, the best
gradient iterate and the Nelder–Mead best.

``--scan RESULT_JSON`` (a diagnostic, nothing tuned): the training objective along the line in
log p from that result's "tuned" to its "gradient_free" parameters (t = 0, 0.2, ..., 1) and with
each of the latter's parameters × 0.98 and × 1.02, written to ``--json``: whether the two results
lie in one valley, and how flat it is.

Differences from the issue's specification (scaled to the shared 2-core machine): seeds of
``--duration`` s (default 60 s with 10 s spin-up left out, not 600 s), ``--sections`` sections per
blade (default 9, not 40), 8 × 8-point boxes (``--ny``), ``--iters`` iterations. The settings are
in the JSON's "config".

JSON: ``{"baseline": T, "tuned": T, "gradient_free": T, "simulations": {"gradient_to_match": n,
"gradient_free": n, "gradient_total": n, "gradient_to_match_with_monitor": n, "monitor_total": n,
"ratio": r, "ratio_with_monitor": r, "final_iterate": n, "final_iterate_training_objective": J,
"best_within_fifth_training_objective": J, "equal_budget": {"gradient_budget", "step", "evaluations",
"gradient_free", "best", "gradient_to_match", "gradient_to_match_with_monitor", "ratio",
"ratio_with_monitor"}}, "relative_change": {...}, "acceptance": {...},
"params": {...}, "training": {...}, "config": {...}}``, T = ``{"objective", "energy_J",
"root_My_DEL_Nm", "tower_fa_DEL_Nm", "speed_penalty", "max_rotor_speed_rpm"}`` on the held-out
seeds; "params" labelled by the leaves' own names.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import harpy_jax as hj  # noqa: E402
from harpy_jax.sim.simulate import build, with_sections  # noqa: E402
from harpy_jax.tune import Constraint, ObjectiveSpec, Plant, evaluate_terms, filter_spec  # noqa: E402
from harpy_jax.tune.cases import appendix_d_controller, turbulent_cases  # noqa: E402
from harpy_jax.tune.gradient import GRADIENT_MODES  # noqa: E402
from harpy_jax.tune.optimize import PARAMETRISATIONS, RESULTS, SCHEDULES, _leaf_names, to_host, tune  # noqa: E402

SPEEDS = (14.0, 16.0, 18.0)
NAMES = ("pitch_kp", "pitch_ki", "inv_k1", "torque_kp")
WEIGHTS = {"root_My_DEL_Nm": 1.0, "tower_fa_DEL_Nm": 1.0, "speed_penalty": 1.0}


def where(p):
    return tuple(getattr(p.controller, n) for n in NAMES)


def report(spec, terms):
    return {
        "objective": float(spec.combine(terms)[0]),
        "energy_J": terms["energy_J"],
        "root_My_DEL_Nm": terms["root_My_DEL_Nm"],
        "tower_fa_DEL_Nm": terms["tower_fa_DEL_Nm"],
        "speed_penalty": terms["speed_penalty"],
        "max_rotor_speed_rpm": terms["peak_rotor_speed_rpm"],
    }


def matching(traj, nm_runs, n_train, budget_evals=None):
    """The gradient-free target and the simulations the gradient method needed to reach it.

    ``traj``: the gradient method's monitored iterates, ``(simulations, simulations with the
    monitor's, objective on all training seeds)``; ``nm_runs``: the Nelder–Mead runs, each
    ``{"step", "history": [(evaluation, objective, x), ...]}`` (one evaluation = ``n_train``
    simulations); ``budget_evals``: the evaluations each Nelder–Mead run is given (None: all it
    made). A run cut after k evaluations *is* the run given k: scipy's Nelder–Mead evaluates the
    same sequence whatever its ``maxfev``, which only decides when it stops (checked in
    tests/test_experiment_tuning.py). The target is the best of the runs (the strongest
    gradient-free result). Returns ``{"step", "evaluations", "gradient_free" (its simulations),
    "best", "best_x", "gradient_to_match", "gradient_to_match_with_monitor", "ratio",
    "ratio_with_monitor"}``; ``gradient_to_match`` is None where no monitored iterate reached it.
    """
    cut = [{**r, "history": list(r["history"])[:budget_evals] if budget_evals is not None else list(r["history"])}
           for r in nm_runs]
    run = min(cut, key=lambda r: min(h[1] for h in r["history"]))
    best = min(run["history"], key=lambda h: h[1])
    sims = len(run["history"]) * n_train
    reached = [(n, nm_) for n, nm_, v in traj if v <= best[1]]
    to_match = int(reached[0][0]) if reached else None
    with_monitor = int(reached[0][1]) if reached else None
    return {"step": run["step"], "evaluations": len(run["history"]), "gradient_free": sims, "best": best[1],
            "best_x": list(best[2]), "gradient_to_match": to_match, "gradient_to_match_with_monitor": with_monitor,
            "ratio": None if to_match is None else to_match / sims,
            "ratio_with_monitor": None if with_monitor is None else with_monitor / sims}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--spinup", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=0.02)
    ap.add_argument("--sections", type=int, default=9)
    ap.add_argument("--ny", type=int, default=8)
    ap.add_argument("--rigid", action="store_true")
    ap.add_argument("--train", type=int, default=8)
    ap.add_argument("--heldout", type=int, default=8)
    ap.add_argument("--iters", type=int, default=60)
    ap.add_argument("--batch", type=int, default=1, help="seeds per iteration (0: all training seeds)")
    ap.add_argument("--lr", type=float, default=0.2)
    ap.add_argument("--param", choices=PARAMETRISATIONS, default="log", help="tune.tune's parametrisation")
    ap.add_argument("--schedule", choices=SCHEDULES, default="cosine")
    ap.add_argument("--final-lr", type=float, default=0.1, help="rate at the last step / lr (decayed schedules)")
    ap.add_argument("--eval-every", type=int, default=2, help="monitor interval (minibatch), iterations")
    ap.add_argument("--nm-budget", type=int, default=168,
                    help="Nelder-Mead simulations (at least the gradient method's total)")
    ap.add_argument("--nm-step", type=float, nargs="+", default=[0.0, 0.3],
                    help="Nelder-Mead initial simplex steps (relative, x0 + step e_i; 0: scipy's 5 %%); "
                         "several: one run each, the best of them is the target")
    ap.add_argument("--vr", choices=("none", "sag", "saga"), default="none",
                    help="variance reduction over the training seeds (tune.tune's variance_reduction)")
    ap.add_argument("--average", type=float, default=0.0, help="EMA decay of the iterates (0: none)")
    ap.add_argument("--optimizer", choices=("adam", "sgd"), default="adam")
    ap.add_argument("--result", choices=RESULTS, default="last",
                    help="the tuned iterate: the last (the method's own) or the best by the monitor")
    ap.add_argument("--nm-cache", default=None,
                    help="JSON file of Nelder-Mead runs: reused when every setting they depend on and the "
                         "baseline's training terms are the same, written otherwise")
    ap.add_argument("--plot", default=None, help="convergence plot (PNG)")
    ap.add_argument("--scan", default=None,
                    help="a result JSON: only scan the training objective from its tuned to its gradient-free "
                         "parameters (log-line, t = 0, 0.2, ..., 1) and +-2 %% around the latter, to --json")
    ap.add_argument("--log", default=None, help="JSON-lines log of the gradient method")
    ap.add_argument("--gradient", choices=GRADIENT_MODES, default="auto",
                    help="value and gradient by forward or reverse mode (auto: forward for <= 2 scalar parameters)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()

    tb = with_sections(hj.load_turbine("dtu_10mw"), args.sections)
    om_r = float(tb.controller.rated_rotor_speed)
    case = hj.thesis_case("1.4", duration=args.duration, dt=args.dt, flexible=not args.rigid, rotor_speed=om_r)
    model, _ = build(tb, case)
    plant = Plant.make(model, appendix_d_controller(tb))
    kw = dict(duration=args.duration, dt=args.dt, spinup=args.spinup, ny=args.ny, nz=args.ny)
    tr_seeds = list(range(1, args.train + 1))
    ho_seeds = list(range(101, 101 + args.heldout))
    speeds = lambda seeds: [SPEEDS[i % len(SPEEDS)] for i in range(len(seeds))]  # noqa: E731
    train = turbulent_cases(tb, speeds(tr_seeds), tr_seeds, **kw)
    held = turbulent_cases(tb, speeds(ho_seeds), ho_seeds, **kw)
    ev = jax.jit(evaluate_terms)
    t0 = time.perf_counter()
    base_train = to_host(ev(plant, train))
    print(f"baseline on the training seeds ({time.perf_counter() - t0:.0f} s incl. compile): "
          + ", ".join(f"{k} {v:.5g}" for k, v in base_train.items()), flush=True)
    spec = ObjectiveSpec(weights=WEIGHTS, scales={k: base_train[k] for k in WEIGHTS},
                         constraints=(Constraint("energy_J", 0.995 * base_train["energy_J"], "ge"),), rho=1e4)

    # the tuned leaves relative to their start (x = p / p0, in the flatten order, not NAMES order)
    params0, static = eqx.partition(plant, filter_spec(plant, where))
    leaves0, treedef = jax.tree_util.tree_flatten(params0)
    leaf_names = [n.split(".")[-1] for n in _leaf_names(params0)]
    ref = np.array([float(x) for x in leaves0])

    def training_objective(x):
        pr = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(v) for v in np.asarray(x) * ref])
        return float(spec.combine(to_host(ev(eqx.combine(pr, static), train)))[0])

    if args.scan:
        # the training objective along the log-line from a result's tuned to its gradient-free
        # parameters, and each of the latter's parameters x 0.98 / x 1.02 (clipped to the bounds)
        d = json.loads(Path(args.scan).read_text())
        g, nm = (np.array([d["params"][m][n] for n in leaf_names]) / ref for m in ("tuned", "gradient_free"))
        out = {"scan_of": args.scan, "order": leaf_names, "tuned_relative": g.tolist(), "gradient_free_relative":
               nm.tolist(), "line": [], "around_gradient_free": []}
        for t in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0):
            out["line"].append((t, training_objective(np.exp((1.0 - t) * np.log(g) + t * np.log(nm)))))
            print("line t = %.1f: %.7f" % out["line"][-1], flush=True)
        for k, n in enumerate(leaf_names):
            for fac in (0.98, 1.02):
                x = nm.copy()
                x[k] = np.clip(x[k] * fac, 0.2, 5.0)
                out["around_gradient_free"].append((n, fac, float(x[k]), training_objective(x)))
                print(f"{n} x {fac}: {out['around_gradient_free'][-1][-1]:.7f}", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1))
        return 0

    # ---- gradient method (full batch, or minibatch with a full-training-set monitor) ----
    batch = args.batch or args.train
    t0 = time.perf_counter()

    def show(e):
        full = "" if e["full_objective"] is None else f" (all training seeds {e['full_objective']:.5f})"
        print(f"  iteration {e['iteration']:3d}: objective {e['objective']:.5f}{full}  "
              + " ".join(f"{k.split('.')[-1]}={v:.4g}" for k, v in e["relative"].items()), flush=True)

    res = tune(plant, where, spec, train, iterations=args.iters, batch=batch,
               learning_rates={"pitch": args.lr, "torque": args.lr}, bounds={"pitch": (0.2, 5.0), "torque": (0.2, 5.0)},
               parametrisation=args.param, schedule=args.schedule, final_lr=args.final_lr,
               eval_every=args.eval_every, log=args.log, callback=show,
               variance_reduction=None if args.vr == "none" else args.vr, average=args.average,
               optimizer=args.optimizer, result=args.result, gradient=args.gradient)
    grad_wall = time.perf_counter() - t0
    # (method simulations, method + monitor simulations, full training objective) at the iterates
    # whose full objective is known (every one with the full batch, the monitored ones otherwise)
    traj = [(h["simulations"], h["simulations"] + h["monitor_simulations"], h["full_objective"])
            for h in res.history if h["full_objective"] is not None]
    grad_total = res.n_simulations
    monitor_total = res.n_monitor_simulations

    # ---- Nelder-Mead, same simulation budget, same objective ----
    from scipy.optimize import minimize

    budget_evals = max(1, max(args.nm_budget, grad_total) // args.train)

    def nelder_mead(step):
        hist = []

        def f(x):
            x = np.clip(x, 0.2, 5.0)
            val = training_objective(x)
            hist.append((len(hist) + 1, val, x.tolist()))
            return val if np.isfinite(val) else 1e9

        x0 = np.ones(len(ref))
        simplex = None if step == 0 else np.vstack([x0, x0 + step * np.eye(len(ref))])
        r = minimize(f, x0, method="Nelder-Mead",
                     options={"maxfev": budget_evals, "initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-6})
        hist = hist[:budget_evals]  # scipy may overrun maxfev within its last iteration
        best = min(hist, key=lambda h: h[1])
        return {"step": step, "history": hist, "best": best, "message": str(r.message)}

    t0 = time.perf_counter()
    # what the Nelder-Mead runs depend on; the baseline's training terms fingerprint the simulator
    nm_key = {"duration": args.duration, "spinup": args.spinup, "dt": args.dt, "sections": args.sections,
              "ny": args.ny, "rigid": args.rigid, "train": args.train, "budget_evals": budget_evals,
              "steps": args.nm_step, "baseline_train": base_train}
    cached = None
    if args.nm_cache and Path(args.nm_cache).is_file():
        c = json.loads(Path(args.nm_cache).read_text())
        cached = c["runs"] if c.get("key") == json.loads(json.dumps(nm_key)) else None
    if cached is not None:
        nm_runs = [{**r, "best": tuple(r["best"]), "history": [tuple(h) for h in r["history"]]} for r in cached]
        nm_wall = c["wall_s"]
        print(f"Nelder-Mead: {len(nm_runs)} runs reused from {args.nm_cache} (same settings and baseline)", flush=True)
    else:
        nm_runs = [nelder_mead(st) for st in args.nm_step]
        nm_wall = time.perf_counter() - t0
        if args.nm_cache:
            Path(args.nm_cache).write_text(json.dumps({"key": nm_key, "runs": nm_runs, "wall_s": nm_wall}))
    # the target: the strongest gradient-free result over Nelder-Mead's whole budget (harder than the
    # issue's protocol, which gives it the gradient method's number of simulations: "equal" below)
    full = matching(traj, nm_runs, args.train)
    nm_best = full["best"]
    nm_best_x = np.clip(np.asarray(full["best_x"]), 0.2, 5.0)
    nm_sims = full["gradient_free"]
    fifth = nm_sims / 5.0
    final_full = res.history[-1]["full_objective"]
    gradient_to_match = full["gradient_to_match"]
    to_match_with_monitor = full["gradient_to_match_with_monitor"]
    # the protocol: the gradient-free search given the same number of simulations as the
    # gradient method (its whole evaluations within grad_total), the strongest run's best the target
    equal = matching(traj, nm_runs, args.train, budget_evals=max(1, grad_total // args.train))
    for r in nm_runs:
        print(f"Nelder-Mead (initial step {r['step'] or 'scipy 5 %'}): {len(r['history'])} evaluations "
              f"({len(r['history']) * args.train} simulations), best {r['best'][1]:.5f}", flush=True)
    print(f"gradient method reached {nm_best:.5f} after {gradient_to_match} simulations "
          f"({to_match_with_monitor} with the monitor's)", flush=True)
    print(f"equal budget ({grad_total} simulations each): Nelder-Mead (initial step {equal['step'] or 'scipy 5 %'}) "
          f"best {equal['best']:.5f} after {equal['gradient_free']} simulations; the gradient method reached it "
          f"after {equal['gradient_to_match']} ({equal['gradient_to_match_with_monitor']} with the monitor's)",
          flush=True)

    # ---- held-out evaluation ----
    nm_params = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(v) for v in nm_best_x * ref])
    nm_plant = eqx.combine(nm_params, static)
    held_base = to_host(ev(plant, held))
    held_spec = ObjectiveSpec(weights=WEIGHTS, scales={k: held_base[k] for k in WEIGHTS},
                              constraints=(Constraint("energy_J", 0.995 * held_base["energy_J"], "ge"),), rho=1e4)
    out = {
        "baseline": report(held_spec, held_base),
        "tuned": report(held_spec, to_host(ev(res.plant, held))),
        "gradient_free": report(held_spec, to_host(ev(nm_plant, held))),
        "simulations": {
            "gradient_to_match": gradient_to_match, "gradient_free": nm_sims, "gradient_total": grad_total,
            "gradient_to_match_with_monitor": to_match_with_monitor, "monitor_total": monitor_total,
            "ratio": full["ratio"], "ratio_with_monitor": full["ratio_with_monitor"],
            "final_iterate": grad_total, "final_iterate_training_objective": final_full,
            "best_within_fifth_training_objective": min((v for n, _, v in traj if n <= fifth), default=None),
            "equal_budget": {"gradient_budget": grad_total,
                             **{k: v for k, v in equal.items() if k != "best_x"}},
            "counting": "one simulation = one seed run; a value-and-gradient on b seeds = b; gradient_to_match "
                        "counts the method's value-and-gradient simulations up to and including the first "
                        "iterate whose objective on all training seeds is <= the Nelder-Mead best; with a "
                        "minibatch that objective is a monitor (values on all training seeds, not used by "
                        "the method), whose simulations are counted only in the *_with_monitor figures; "
                        "final_iterate: the method's simulations at its last iterate (its budget, fixed in "
                        "advance by --iters and --batch; no monitor needed to pick it); "
                        "best_within_fifth_training_objective: the best monitored iterate within "
                        "gradient_free / 5 (picked by the monitor); equal_budget: the issue's protocol, every "
                        "Nelder-Mead run given the gradient method's number of simulations (its whole "
                        "evaluations within gradient_budget: the run's first evaluations, which are the run "
                        "that budget gives), the best of the runs the target, ratio = gradient_to_match / "
                        "the target run's simulations",
        },
    }
    b = out["baseline"]
    out["relative_change"] = {
        m: {k: out[m][k] / b[k] - 1.0 for k in b if b[k]} for m in ("tuned", "gradient_free")
    }
    t = out["tuned"]
    out["acceptance"] = {
        "objective_reduction": 1.0 - t["objective"] / b["objective"],
        "objective_reduced_10pct": t["objective"] <= 0.9 * b["objective"],
        "energy_ratio": t["energy_J"] / b["energy_J"],
        "energy_ge_99_5pct": t["energy_J"] >= 0.995 * b["energy_J"],
        "max_speed_over_rated": t["max_rotor_speed_rpm"] / (om_r * 30.0 / np.pi),
        "max_speed_le_1_15_rated": t["max_rotor_speed_rpm"] <= 1.15 * om_r * 30.0 / np.pi,
        "gradient_within_fifth": gradient_to_match is not None and gradient_to_match <= nm_sims / 5.0,
        "gradient_within_fifth_with_monitor": to_match_with_monitor is not None
        and to_match_with_monitor <= nm_sims / 5.0,
        "gradient_within_fifth_equal_budget": equal["ratio"] is not None and equal["ratio"] <= 0.2,
        "final_iterate_training_objective": final_full,
        "final_iterate_le_nelder_mead_best": final_full is not None and final_full <= nm_best,
        "final_iterate_within_fifth": final_full is not None and final_full <= nm_best and grad_total <= fifth,
    }
    out["params"] = {
        "order": leaf_names,
        "baseline": dict(zip(leaf_names, ref.tolist())),
        "tuned": dict(zip(leaf_names, [float(v) for v in jax.tree_util.tree_leaves(res.params)])),
        "gradient_free": dict(zip(leaf_names, (nm_best_x * ref).tolist())),
    }
    out["training"] = {"gradient": traj,
                       "gradient_free": {str(r["step"]): [(i * args.train, v) for i, v, _ in r["history"]]
                                         for r in nm_runs},
                       "nelder_mead_best": nm_best, "baseline_terms": base_train}
    out["config"] = {
        "speeds_m_s": list(SPEEDS), "train_seeds": tr_seeds, "heldout_seeds": ho_seeds, "duration_s": args.duration,
        "spinup_s": args.spinup, "dt": args.dt, "sections": args.sections, "flexible": not args.rigid,
        "box_points": [args.ny, args.ny], "iterations": args.iters, "batch": batch, "lr": args.lr,
        "parametrisation": args.param, "schedule": args.schedule, "final_lr": args.final_lr,
        "eval_every": args.eval_every, "variance_reduction": args.vr, "average": args.average,
        "optimizer": args.optimizer, "result": args.result, "gradient": res.gradient, "nm_initial_steps": args.nm_step,
        "nm_target_step": full["step"],
        "nm_cached": cached is not None,
        "tuned": list(NAMES),
        "objective": "DEL_My/base + DEL_tower/base + speed_penalty/base, energy >= 0.995 base (penalty rho 1e4)",
        "grad_wall_s": grad_wall, "nm_wall_s": nm_wall, "total_wall_s": time.perf_counter() - t_start,
        "nelder_mead_message": {str(r["step"]): r["message"] for r in nm_runs},
    }
    print(json.dumps({k: out[k] for k in ("baseline", "tuned", "gradient_free", "simulations", "acceptance")}, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.5, 4))
        ax.plot([p[0] for p in traj], [p[2] for p in traj], "o-", ms=3,
                label=f"gradient ({args.optimizer}, {args.param}, "
                      + (f"batch {batch})" if args.vr == "none" else f"{args.vr.upper()})"))
        if monitor_total:
            ax.plot([p[1] for p in traj], [p[2] for p in traj], ":", color="C0", alpha=0.5,
                    label="gradient, monitor simulations added")
        for k, r in enumerate(nm_runs):
            ax.plot(*zip(*out["training"]["gradient_free"][str(r["step"])]), "s-", ms=3, color=f"C{k + 1}",
                    label=f"Nelder-Mead (initial step {r['step'] or '5 %'})")
        ax.axhline(nm_best, color="grey", lw=0.8, ls="--")
        ax.axhline(equal["best"], color="grey", lw=0.8, ls="-.",
                   label=f"Nelder-Mead's best in {equal['gradient_free']} simulations (equal budget)")
        ax.axvline(fifth, color="grey", lw=0.8, ls=":", label=f"1/5 of Nelder-Mead's {nm_sims} simulations")
        ax.set_xlabel("simulations (seed runs)")
        ax.set_ylabel("objective on all training seeds")
        ax.set_title("005: DTU 10 MW pitch controller")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
