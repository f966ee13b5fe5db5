"""The optax tuning loop: seeds drawn per iteration, bounds by projection, held-out evaluation.

The tuned parameters are the leaves :func:`~harpy_jax.tune.plant.filter_spec` picks out of a
:class:`~harpy_jax.tune.plant.Plant`. They are optimised *relative to their start*, so that gains
of very different magnitude (a pitch gain ~1, a torque gain ~1e7) share one learning rate:
``parametrisation="relative"`` (default) optimises x = p / p₀ (x₀ = 1; a parameter whose start is
0 is used as is, x = p); ``"log"`` optimises y = log(p / p₀) (y₀ = 0, p = p₀ eʸ), so that a step of
adam is a *factor* on the parameter, the same for a move ×2 as for ×0.5 (every start must be
non-zero). Each leaf gets a *label* (by default "pitch" for the controller's ``pitch_*`` fields,
"torque" for its other fields, "design" for the design factors) and ``optax.partition`` gives each
label its own optimiser (adam with its own learning rate, constant or decayed over the iterations
by ``schedule``: "cosine" or "exponential" down to ``final_lr`` × the rate at the last step); after
each update the parameters are projected onto their ``bounds[label] = (lo, hi)`` (relative: p / p₀
in [lo, hi] for either parametrisation).

Every iteration draws ``batch`` cases from the training set (``numpy`` generator ``seed``), takes a
value-and-gradient of the objective on them (one compiled function: the batch size is fixed),
steps, projects, updates the augmented-Lagrangian multipliers, and appends a JSON line to
``log``. With a minibatch (``batch`` < the training cases) the objective on the *full* training
set is a monitor, evaluated (values only) every ``eval_every`` iterations and at the last one;
its simulations are counted apart (:attr:`TuneResult.n_monitor_simulations`), not in the method's
:attr:`TuneResult.n_simulations`; the batch's energy (a sum over its cases,
:data:`~harpy_jax.tune.objective.EXTENSIVE`) is scaled by n_train / batch, so that a constraint set
on the training set applies to the batch. The result (``result="best"``) holds the best iterate by
the full training objective (the full batch's own value, or the monitor; without a monitor the last
iterate) — with a minibatch that choice uses the monitor's simulations — or (``result="last"``) the
last iterate, the method's own result at the budget of ``iterations`` (the monitor then only
reports); and the held-out terms of the start and of that iterate.

**Variance reduction** over the finite training set (``variance_reduction``): the objective of
the training set is a function of the per-case terms (:func:`~harpy_jax.tune.objective.pool_terms`:
energy a sum, DELs power means, ...). The loop keeps a table of every case's terms and of its last
*contribution* to the gradient; each iteration simulates one case i (value-and-gradient, one
simulation) and differentiates the full objective pooled from the table with case i's terms fresh:
its value is an estimate of the training objective (the stale entries at older iterates), its
gradient c_i case i's contribution (through case i alone; the others' terms held). With
h_i = n c_i: "sag" (Schmidt, Le Roux & Bach 2013) steps along mean_j h_j after replacing entry i;
"saga" (Defazio, Bach & Lacoste-Julien 2014) along h_i,new − h_i,old + mean_j h_j,old (unbiased
over i). The first pass visits every case once in a random order (those n simulations count) and
steps along the mean over the cases known so far (both methods; a contribution computed with k
cases known is scaled by k). The direction goes to the optimiser (``optimizer``: "adam" or
"sgd", per label as above); the energy constraint's penalty is that of the pooled energy, the
training set's. ``average`` > 0 keeps an exponential moving average of the iterates (decay
``average``, bias-corrected as optax's ``ema``); the monitor and the result are then the averaged
iterate's.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._errors import InputError
from .gradient import resolve_mode, value_and_grad
from .objective import TERMS, Cases, ObjectiveSpec, evaluate_terms, make_objective, pool_terms
from .plant import Plant, filter_spec


def _leaf_names(params) -> list[str]:
    paths = jax.tree_util.tree_flatten_with_path(params)[0]
    return [jax.tree_util.keystr(p) for p, _ in paths]


def default_label(name: str) -> str:
    if ".design." in name or name.startswith(".design"):
        return "design"
    if "pitch" in name:
        return "pitch"
    return "torque"


@dataclass
class TuneResult:
    """What :func:`tune` returns.

    Attributes:
        plant: the plant with the best parameters (None from :func:`descend`).
        params: the best parameters (the filtered part of the plant).
        history: one dict per iteration (what the log holds).
        evaluations: (iteration, full-training-set objective) pairs.
        n_simulations: the method's simulations: one per case in each value-and-gradient.
        n_monitor_simulations: simulations of the full-training-set monitor (values only; minibatch).
        heldout_start, heldout_best: terms on the held-out cases (None without them; their
            2 × held-out simulations are in neither count).
        gradient: the gradient mode :func:`tune` used ("reverse" or "forward"; None from
            :func:`descend`).
    """

    plant: Plant | None
    params: object
    history: list = field(default_factory=list)
    evaluations: list = field(default_factory=list)
    n_simulations: int = 0
    n_monitor_simulations: int = 0
    heldout_start: dict | None = None
    heldout_best: dict | None = None
    gradient: str | None = None


def to_host(tree):
    return jax.tree_util.tree_map(lambda x: float(x) if np.ndim(x) == 0 else np.asarray(x).tolist(), tree)


class _ByIdentity:
    """A static jit argument equal only to itself (an :class:`ObjectiveSpec` holds dicts)."""

    __slots__ = ("obj",)

    def __init__(self, obj):
        self.obj = obj

    def __hash__(self):
        return id(self.obj)

    def __eq__(self, other):
        return isinstance(other, _ByIdentity) and other.obj is self.obj


def _params_of(x, ref_tree, log_p):
    """p = p₀ eˣ (``log_p``) or p₀ x; ``log_p`` a traced bool (one compilation for both; the
    exponent is masked, so a large relative x gives no inf · 0 in the other branch's gradient)."""
    return jax.tree_util.tree_map(lambda xi, r: jnp.where(log_p, jnp.exp(jnp.where(log_p, xi, 0.0)), xi) * r,
                                  x, ref_tree)


def _loss_fn(x, ref_tree, log_p, spec, static, cases, lam, extent=1.0):
    return make_objective(spec.obj)(_params_of(x, ref_tree, log_p), static, cases, lam, extent)


def _case_loss_fn(x, ref_tree, log_p, spec, static, cases, i, table, mask, lam):
    """The objective of all ``cases`` from the per-case terms ``table`` with case ``i``'s simulated
    afresh (:func:`~harpy_jax.tune.objective.pool_terms`; one simulation): its gradient is case
    i's contribution to the full gradient at the table's statistics."""
    plant = eqx.combine(_params_of(x, ref_tree, log_p), static)
    t_i = evaluate_terms(plant, cases.take(jnp.reshape(i, (1,))))
    tab = {k: table[k].at[i].set(t_i[k]) for k in TERMS}
    pooled = pool_terms(tab, mask.at[i].set(1.0), plant)
    val, parts = spec.obj.combine(pooled, lam)
    return val, {"terms": pooled, "parts": parts, "stats": t_i}


# module-level, so that repeated :func:`tune` calls on the same plant, spec and batch size (with
# other rates, schedules or parametrisation) reuse the compiled simulation; one per gradient mode
# (:mod:`~harpy_jax.tune.gradient`)
_loss = eqx.filter_jit(_loss_fn)
_VALUE_AND_GRAD = {m: eqx.filter_jit(value_and_grad(_loss_fn, m, has_aux=True)) for m in ("reverse", "forward")}
_CASE_VALUE_AND_GRAD = {m: eqx.filter_jit(value_and_grad(_case_loss_fn, m, has_aux=True))
                        for m in ("reverse", "forward")}


PARAMETRISATIONS = ("relative", "log")
SCHEDULES = ("constant", "cosine", "exponential")
VARIANCE_REDUCTIONS = (None, "sag", "saga")
OPTIMIZERS = ("adam", "sgd")
RESULTS = ("best", "last")


def _rate(lr: float, schedule: str, iterations: int, final_lr: float):
    """adam's rate: a constant, or decayed from ``lr`` to ``final_lr · lr`` at the last step."""
    steps = max(iterations - 1, 1)
    if schedule == "constant":
        return lr
    if schedule == "cosine":
        return optax.cosine_decay_schedule(lr, decay_steps=steps, alpha=final_lr)
    return optax.exponential_decay(lr, transition_steps=steps, decay_rate=final_lr)


def _sum_rows(table, rows):
    """Σ over the table's leading axis of ``rows`` (n,) × each entry."""
    return jax.tree_util.tree_map(lambda t: jnp.tensordot(jnp.asarray(rows, t.dtype), t, axes=1), table)


def descend(params0, value_and_grad, n_cases: int, *, value=None, iterations: int = 10, batch: int | None = None,
            learning_rates: dict | None = None, bounds: dict | None = None, label_fn=default_label, seed: int = 0,
            eval_every: int = 0, parametrisation: str = "relative", schedule: str = "constant",
            final_lr: float = 0.1, multipliers=None, update_multipliers=None, log: str | Path | None = None,
            callback=None, error_path: str = "tune", variance_reduction: str | None = None,
            case_value_and_grad=None, case_stats0=None, average: float = 0.0,
            optimizer: str = "adam", result: str = "best") -> TuneResult:
    """The optax loop of :func:`tune` on any objective of a parameter pytree ``params0``
    (module docstring: parametrisation, labels, rates, schedules, bounds, minibatch, monitor,
    variance reduction, averaging).

    ``value_and_grad(x, ref, log_flag, idx, lam) -> ((value, aux), grad)`` with respect to the
    optimised variable ``x``: the parameters are ``_params_of(x, ref, log_flag)``, ``idx`` the
    (sorted, host) indices of the batch's cases or None for all ``n_cases``, ``lam`` the
    multipliers; ``aux`` may hold "terms" and "parts" (logged; ``update_multipliers(lam, terms)``
    after each step). ``value(x, ref, log_flag, lam) -> (value, aux)`` on all cases is the monitor
    (minibatch or variance reduction only). The result's ``plant`` is None.

    With ``variance_reduction`` ("sag" or "saga"; ``batch`` is then 1) the loop calls
    ``case_value_and_grad(x, ref, log_flag, i, table, mask, lam) -> ((value, aux), grad)`` instead:
    ``i`` the case (a JAX integer), ``table`` the per-case statistics (``case_stats0``'s pytree with
    a leading axis of ``n_cases``; entry i stale), ``mask`` (n,) 1 for the known entries; ``value``
    the objective of all cases from the table with case i's fresh statistics ``aux["stats"]``,
    ``grad`` its gradient through case i alone (case i's contribution to the full gradient).
    """
    if parametrisation not in PARAMETRISATIONS:
        raise InputError(error_path, "parametrisation", f"one of {PARAMETRISATIONS}", parametrisation)
    if schedule not in SCHEDULES:
        raise InputError(error_path, "schedule", f"one of {SCHEDULES}", schedule)
    if not 0.0 < final_lr <= 1.0:
        raise InputError(error_path, "final_lr", "a fraction of the rate in (0, 1]", final_lr)
    if variance_reduction not in VARIANCE_REDUCTIONS:
        raise InputError(error_path, "variance_reduction", f"one of {VARIANCE_REDUCTIONS}", variance_reduction)
    if variance_reduction and (case_value_and_grad is None or case_stats0 is None):
        raise InputError(error_path, "variance_reduction", "case_value_and_grad and case_stats0 with it", None)
    if not 0.0 <= average < 1.0:
        raise InputError(error_path, "average", "an EMA decay in [0, 1) (0: no averaging)", average)
    if optimizer not in OPTIMIZERS:
        raise InputError(error_path, "optimizer", f"one of {OPTIMIZERS}", optimizer)
    if result not in RESULTS:
        raise InputError(error_path, "result", f"one of {RESULTS}", result)
    leaves0, treedef = jax.tree_util.tree_flatten(params0)
    names = _leaf_names(params0)
    labels = [label_fn(n) for n in names]
    log_p = parametrisation == "log"
    if log_p:
        for n, x in zip(names, leaves0):
            if not np.all(np.asarray(x) != 0):
                raise InputError(error_path, f"params {n}", "a non-zero start for parametrisation 'log'",
                                 float(np.min(np.abs(x))))
    ref = [jnp.where(x != 0, x, 1.0) for x in leaves0]
    learning_rates = {"pitch": 0.05, "torque": 0.05, "design": 0.02, **(learning_rates or {})}
    bounds = {"pitch": (0.2, 5.0), "torque": (0.2, 5.0), "design": (0.5, 1.5), **(bounds or {})}
    for lb in set(labels):
        if lb not in learning_rates or lb not in bounds:
            raise InputError(error_path, f"label {lb}", "a learning rate and bounds for every label", lb)
    x0 = [jnp.zeros_like(x) if log_p else x / r for x, r in zip(leaves0, ref)]
    label_tree = jax.tree_util.tree_unflatten(treedef, labels)
    opt = optax.adam if optimizer == "adam" else optax.sgd
    tx = optax.partition({lb: opt(_rate(learning_rates[lb], schedule, iterations, final_lr))
                          for lb in set(labels)}, label_tree)
    x = jax.tree_util.tree_unflatten(treedef, x0)
    opt_state = tx.init(x)
    to_x = (lambda v: jnp.log(jnp.asarray(v))) if log_p else jnp.asarray
    lo = jax.tree_util.tree_unflatten(treedef, [to_x(bounds[lb][0]) for lb in labels])
    hi = jax.tree_util.tree_unflatten(treedef, [to_x(bounds[lb][1]) for lb in labels])
    ref_tree = jax.tree_util.tree_unflatten(treedef, ref)
    log_flag = jnp.asarray(log_p)
    vr = variance_reduction
    batch = 1 if vr else (n_cases if batch is None else min(batch, n_cases))
    rng = np.random.default_rng(seed)
    if vr:
        n = n_cases
        # h_j = n_known(when stored) · case j's contribution: a per-case gradient on the scale of the
        # full gradient (contributions computed while only k cases were known are k/n of theirs)
        h_table = jax.tree_util.tree_map(lambda v: jnp.zeros((n,) + v.shape, v.dtype), x)
        s_table = jax.tree_util.tree_map(lambda v: jnp.zeros((n,) + jnp.shape(v), jnp.result_type(float)), case_stats0)
        mask = np.zeros(n)
        first_pass = [int(i) for i in rng.permutation(n)]
    lam = multipliers
    res = TuneResult(plant=None, params=params0)
    best = (np.inf, x)
    x_avg, n_avg = x, 0
    logf = open(log, "w") if log else None

    try:
        for it in range(iterations + 1):
            x_eval = x if not average else x_avg
            t0 = time.perf_counter()
            if vr:
                i = first_pass[it] if it < n else int(rng.integers(n))
                idx = np.asarray([i])
                (val, aux), g = case_value_and_grad(x, ref_tree, log_flag, jnp.asarray(i), s_table,
                                                    jnp.asarray(mask), lam)
            else:
                idx = np.sort(rng.choice(n_cases, size=batch, replace=False)) if batch < n_cases else None
                (val, aux), g = value_and_grad(x, ref_tree, log_flag, idx, lam)
            jax.block_until_ready(g)
            res.n_simulations += batch
            wall = time.perf_counter() - t0
            full = None
            if idx is None and not average:
                full = float(val)
            elif value is not None and eval_every and (it % eval_every == 0 or it == iterations):
                full = float(value(x_eval, ref_tree, log_flag, lam)[0])
                res.n_monitor_simulations += n_cases
            if full is not None:
                res.evaluations.append((it, full))
                if full < best[0]:
                    best = (full, x_eval)
            elif value is None or not eval_every:
                best = (np.inf, x_eval)  # no monitor: the last iterate (or average)
            gl = jax.tree_util.tree_leaves(g)
            entry = {
                "iteration": it, "objective": float(val), "full_objective": full,
                "batch": list(range(n_cases)) if idx is None else idx.tolist(),
                "wall_s": wall, "simulations": res.n_simulations, "monitor_simulations": res.n_monitor_simulations,
                "params": {n: float(v) for n, v in zip(names, jax.tree_util.tree_leaves(_params_of(x, ref_tree, log_flag)))},
                "relative": {n: float(jnp.exp(v) if log_p else v) for n, v in zip(names, jax.tree_util.tree_leaves(x))},
                "grad": {n: float(v) for n, v in zip(names, gl)},
                "terms": to_host(aux.get("terms", {})), "parts": to_host(aux.get("parts", {})),
                "multipliers": None if lam is None else np.asarray(lam).tolist(),
            }
            if average:
                entry["average"] = {nm: float(jnp.exp(v) if log_p else v)
                                    for nm, v in zip(names, jax.tree_util.tree_leaves(x_avg))}
            if not all(np.all(np.isfinite(np.asarray(v))) for v in gl):
                raise FloatingPointError(f"tune: non-finite gradient at iteration {it}: {entry['grad']}")
            if vr:
                # the table: case i's statistics and its contribution; the direction (module docstring)
                seen_before = mask[i] > 0
                mask[i] = 1.0
                k = mask.sum()
                h_new = jax.tree_util.tree_map(lambda v: k * v, g)
                s_table = jax.tree_util.tree_map(lambda t, v: t.at[i].set(v), s_table, aux["stats"])
                saga_step = vr == "saga" and seen_before and k == n
                if saga_step:
                    mean_old = _sum_rows(h_table, np.full(n, 1.0 / n))
                    g = jax.tree_util.tree_map(lambda hn, t, m: hn - t[i] + m, h_new, h_table, mean_old)
                h_table = jax.tree_util.tree_map(lambda t, v: t.at[i].set(v), h_table, h_new)
                if not saga_step:
                    g = _sum_rows(h_table, mask / k)  # SAG (and SAGA's first pass): the table's mean
                entry["direction"] = {n_: float(v) for n_, v in zip(names, jax.tree_util.tree_leaves(g))}
            res.history.append(entry)
            if logf:
                logf.write(json.dumps(entry) + "\n")
                logf.flush()
            if callback is not None:
                callback(entry)
            if it == iterations:
                break
            updates, opt_state = tx.update(g, opt_state, x)
            x = optax.apply_updates(x, updates)
            x = jax.tree_util.tree_map(lambda v, a, b: jnp.clip(v, a, b), x, lo, hi)
            if average:
                # EMA of the iterates with optax's bias correction: the mean of the iterates so far
                # weighted by average^(age); the projected iterates' average stays within the bounds
                n_avg += 1
                c = (1.0 - average) / (1.0 - average**n_avg)
                x_avg = jax.tree_util.tree_map(lambda a, v: a + c * (v - a), x_avg, x)
            if update_multipliers is not None:
                lam = update_multipliers(lam, aux["terms"])
    finally:
        if logf:
            logf.close()
    res.params = _params_of(best[1] if result == "best" else x_eval, ref_tree, log_flag)
    return res


def tune(plant: Plant, where, spec: ObjectiveSpec, train: Cases, *, heldout: Cases | None = None,
         iterations: int = 10, batch: int | None = None, learning_rates: dict | None = None,
         bounds: dict | None = None, label_fn=default_label, seed: int = 0, eval_every: int = 0,
         parametrisation: str = "relative", schedule: str = "constant", final_lr: float = 0.1,
         log: str | Path | None = None, callback=None, variance_reduction: str | None = None,
         average: float = 0.0, optimizer: str = "adam", result: str = "best",
         gradient: str = "auto") -> TuneResult:
    """Tune the leaves ``where(plant)`` picks (module docstring; the loop is :func:`descend`).
    ``learning_rates`` and ``bounds`` map labels to the optimiser's rate and to relative (lo, hi);
    defaults 0.05 and (0.2, 5); ``final_lr``: the decayed schedules' last rate over the first;
    ``variance_reduction``: None, "sag" or "saga" (one case per iteration, a table of the per-case
    terms and contributions); ``average``: EMA decay of the iterates (0: none); ``optimizer``:
    "adam" or "sgd"; ``result``: "best" (by the full training objective) or "last" (the last
    iterate); ``gradient``: "reverse", "forward" or "auto" (:mod:`~harpy_jax.tune.gradient`:
    forward mode for at most ``FORWARD_MAX_PARAMS`` scalar parameters; the values and gradients
    are the same to rounding). The mode used is :attr:`TuneResult.gradient`."""
    params0, static = eqx.partition(plant, filter_spec(plant, where))
    key = _ByIdentity(spec)
    mode = resolve_mode(gradient, params0, "tune", "gradient")
    vg_fn, case_vg_fn = _VALUE_AND_GRAD[mode], _CASE_VALUE_AND_GRAD[mode]

    def vg(x, ref, log_flag, idx, lam):
        if idx is None:
            return vg_fn(x, ref, log_flag, key, static, train, lam)
        # a minibatch stands for the training set: its energy × n_train / batch (objective.EXTENSIVE)
        return vg_fn(x, ref, log_flag, key, static, train.take(idx), lam, jnp.asarray(train.n_cases / len(idx)))

    def value(x, ref, log_flag, lam):
        return _loss(x, ref, log_flag, key, static, train, lam)

    def case_vg(x, ref, log_flag, i, table, mask, lam):
        return case_vg_fn(x, ref, log_flag, key, static, train, i, table, mask, lam)

    res = descend(params0, vg, train.n_cases, value=value, iterations=iterations, batch=batch,
                  variance_reduction=variance_reduction, case_value_and_grad=case_vg,
                  case_stats0={k: 0.0 for k in TERMS}, average=average, optimizer=optimizer, result=result,
                  learning_rates=learning_rates, bounds=bounds, label_fn=label_fn, seed=seed, eval_every=eval_every,
                  parametrisation=parametrisation, schedule=schedule, final_lr=final_lr,
                  multipliers=spec.initial_multipliers(), update_multipliers=spec.update_multipliers, log=log,
                  callback=callback)
    res.plant = eqx.combine(res.params, static)
    res.gradient = mode
    if heldout is not None:
        ev = eqx.filter_jit(evaluate_terms)
        res.heldout_start = to_host(ev(plant, heldout))
        res.heldout_best = to_host(ev(res.plant, heldout))
    return res


def plot_convergence(history: list, path, title: str = "harpy tune", evaluations=None):
    """Objective per iteration (batch) and the full-training-set evaluations, to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    it = [h["iteration"] for h in history]
    ax.plot(it, [h["objective"] for h in history], "o-", label="objective (batch)")
    if evaluations:
        e = np.asarray(evaluations)
        ax.plot(e[:, 0], e[:, 1], "s--", label="objective (all training cases)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
