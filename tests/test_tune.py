"""harpy_jax.tune: objective API, constraints, checkpointed loops, the optax loop, `harpy tune`.

References: the constraint terms against their closed forms (quadratic penalty ρ/2 max(0, g)²;
the PHR augmented Lagrangian (max(0, λ + ρ g)² − λ²)/(2ρ) and its multiplier update, Nocedal &
Wright §17.4); the checkpointed loops against the plain scan (the same arithmetic: values and
gradients equal to rounding); the DEL of the objective against :mod:`harpy_jax.fatigue` with the
cycles counted by ``rainflow`` directly; the closed loop at constant wind against the drivetrain
balance (3.101: dΩ/dt = 0 at equilibrium torque).
"""

from __future__ import annotations

import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.fatigue import del_1hz, rainflow_cycles
from harpy_jax.sim.simulate import build, with_sections
from harpy_jax.tune import (
    Cases,
    Constraint,
    Design,
    ObjectiveSpec,
    Plant,
    evaluate_terms,
    filter_spec,
    make_objective,
    simulate_cases,
)
from harpy_jax.tune.cases import appendix_d_controller
from harpy_jax.tune.objective import del_1hz_pooled, smooth_max
from harpy_jax.wind import PowerLawShear


@pytest.fixture(scope="module")
def tiny():
    """DTU 10 MW with 5 sections per blade, rigid, quasi-steady-free options as the thesis's 1.0."""
    tb = with_sections(hj.load_turbine("dtu_10mw"), 5)
    model, _ = build(tb, hj.thesis_case("1.0", duration=1.0, flexible=False, dt=0.05))
    return tb, model


def steady_cases(tb, speeds, omega, pitch, n_steps, **kw):
    n = len(speeds)
    f = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    wind = PowerLawShear(speed=f(speeds), ref_height=jnp.full((n,), float(tb.rotor.hub_height)),
                         exponent=jnp.zeros((n,)), yaw=jnp.zeros((n,)))
    return Cases(wind=wind, rotor_speed=jnp.full((n,), omega), pitch=jnp.full((n,), pitch), n_steps=n_steps, **kw)


def test_filter_spec_partition_combine(tiny):
    tb, model = tiny
    plant = Plant.make(model, appendix_d_controller(tb))
    where = lambda p: (p.controller.pitch_kp, p.design.chord_scale)  # noqa: E731
    params, static = eqx.partition(plant, filter_spec(plant, where))
    leaves = jax.tree_util.tree_leaves(params)
    assert len(leaves) == 2
    assert float(params.controller.pitch_kp) == pytest.approx(1.06713)
    back = eqx.combine(params, static)
    assert eqx.tree_equal(back, plant)


def test_penalty_and_augmented_lagrangian_closed_forms():
    terms = {"energy_J": jnp.asarray(0.99), "speed_penalty": jnp.asarray(2.0)}
    c = (Constraint("energy_J", 1.0, "ge"),)
    pen = ObjectiveSpec(weights={"speed_penalty": 3.0}, scales={"speed_penalty": 4.0}, constraints=c, rho=100.0)
    val, parts = pen.combine(terms)
    g = (1.0 - 0.99) / 1.0
    assert float(parts["speed_penalty"]) == pytest.approx(3.0 * 2.0 / 4.0)
    assert float(val) == pytest.approx(1.5 + 0.5 * 100.0 * g**2)
    # satisfied: no penalty
    assert float(pen.combine({**terms, "energy_J": jnp.asarray(1.2)})[0]) == pytest.approx(1.5)
    al = ObjectiveSpec(weights={"speed_penalty": 3.0}, scales={"speed_penalty": 4.0}, constraints=c,
                       method="augmented_lagrangian", rho=100.0)
    lam = jnp.asarray([0.7])
    val_al, _ = al.combine(terms, lam)
    assert float(val_al) == pytest.approx(1.5 + (max(0.7 + 100.0 * g, 0.0) ** 2 - 0.7**2) / 200.0)
    assert float(al.update_multipliers(lam, terms)[0]) == pytest.approx(0.7 + 100.0 * g)
    assert float(al.update_multipliers(lam, {**terms, "energy_J": jnp.asarray(1.5)})[0]) == 0.0
    with pytest.raises(hj.InputError):
        ObjectiveSpec(weights={"no_such_term": 1.0})


def test_pooled_del_matches_fatigue_module_and_has_fd_gradient():
    rng = np.random.default_rng(3)
    sig = np.cumsum(rng.normal(size=(2, 300)), axis=1)
    dt = 0.1
    got = float(jax.jit(lambda x: del_1hz_pooled(x, 4.0, dt))(jnp.asarray(sig)))
    # pooled: Σ over both signals' cycles / (2 · 300 · dt)
    c0, c1 = rainflow_cycles(sig[0]), rainflow_cycles(sig[1])
    both = np.concatenate([sig[0], sig[1]])
    from harpy_jax.fatigue import Cycles

    cyc = Cycles(np.concatenate([c0.i_start, c1.i_start + 300]), np.concatenate([c0.i_end, c1.i_end + 300]),
                 np.concatenate([c0.count, c1.count]))
    ref = float(del_1hz(jnp.asarray(both), cyc, 4.0, 600 * dt))
    assert got == pytest.approx(ref, rel=1e-12)
    # gradient with respect to a scale of the signal: DEL is 1-homogeneous
    g = jax.jit(jax.grad(lambda a: del_1hz_pooled(a * jnp.asarray(sig), 4.0, dt)))(1.0)
    assert float(g) == pytest.approx(ref, rel=1e-10)


def test_smooth_max_bounds():
    x = jnp.linspace(0.0, 1.0, 101)
    m = float(smooth_max(x, 200.0))
    assert 1.0 - math.log(101) / 200.0 <= m <= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["segments", "recursive"])
def test_checkpointed_loop_equals_plain_scan(tiny, mode):
    """Values and gradients of a prescribed-speed run: checkpointing changes memory, not results."""
    tb, model = tiny
    plant = Plant.make(model)
    base = steady_cases(tb, [9.0], 0.75, 0.0, 12, closed_loop=False, checkpoint="none")

    def f(design, cases):
        p = eqx.tree_at(lambda q: q.design, plant, design)
        out = simulate_cases(p, cases)
        return jnp.mean(out["aero_power"]) / 1e6 + jnp.mean(out["root_mx"]) / 1e6

    d0 = Design.identity()
    v0, g0 = jax.jit(jax.value_and_grad(f))(d0, base)
    ck = Cases(wind=base.wind, rotor_speed=base.rotor_speed, pitch=base.pitch, n_steps=12, closed_loop=False,
               checkpoint=mode, segment=5)
    v1, g1 = jax.jit(jax.value_and_grad(f))(d0, ck)
    assert float(v1) == pytest.approx(float(v0), rel=1e-13)
    for a, b in zip(jax.tree_util.tree_leaves(g0), jax.tree_util.tree_leaves(g1)):
        assert float(a) == pytest.approx(float(b), rel=1e-10, abs=1e-14)
    assert abs(float(g0.chord_scale)) > 0


@pytest.mark.slow
@pytest.mark.parametrize("unroll", [True, False])
def test_remat_stages_same_values_and_gradients(tiny, unroll):
    """``SimModel.remat_stages`` (the tuning plant's default) recomputes each RK4 stage in the
    backward pass: values and gradients equal to rounding those of the stored stages, for the
    unrolled and the scanned stage forms (closed loop, the time loop checkpointed)."""
    import dataclasses

    tb, model = tiny
    model = dataclasses.replace(model, unroll_stages=unroll)
    cases = steady_cases(tb, [12.0], float(tb.controller.rated_rotor_speed), math.radians(4.0), 12, segment=4)

    def vg(remat):
        plant = Plant.make(model, appendix_d_controller(tb), remat_stages=remat)
        assert plant.model.remat_stages is remat

        def f(ctrl):
            out = simulate_cases(eqx.tree_at(lambda p: p.controller, plant, ctrl), cases)
            return jnp.mean(out["electrical_power"]) / 1e7 + jnp.mean(out["root_mx"]) / 1e7 + jnp.mean(out["pitch"])

        return jax.jit(jax.value_and_grad(f))(plant.controller)

    (v0, g0), (v1, g1) = vg(False), vg(True)
    assert float(v1) == pytest.approx(float(v0), rel=1e-13)
    gains = lambda g: np.asarray([float(g.pitch_kp), float(g.pitch_ki), float(g.torque_kp)])  # noqa: E731
    np.testing.assert_allclose(gains(g1), gains(g0), rtol=1e-10, atol=1e-14)
    assert np.all(np.abs(gains(g0)[:2]) > 0)


@pytest.mark.slow
def test_objective_value_and_gradient_finite(tiny):
    tb, model = tiny
    plant = Plant.make(model, appendix_d_controller(tb))
    cases = steady_cases(tb, [12.0], float(tb.controller.rated_rotor_speed), math.radians(4.0), 15)
    spec = ObjectiveSpec(weights={"speed_penalty": 1.0, "mean_power_W": -1.0, "root_My_DEL_Nm": 1.0},
                         scales={"mean_power_W": 1e7, "root_My_DEL_Nm": 1e6},
                         constraints=(Constraint("energy_J", 1e12, "ge"),))
    obj = make_objective(spec)
    params, static = eqx.partition(plant, filter_spec(plant, lambda p: (p.controller.pitch_kp, p.controller.torque_kp)))
    (val, aux), g = eqx.filter_jit(jax.value_and_grad(obj, has_aux=True))(params, static, cases)
    assert np.isfinite(float(val))
    assert set(aux["terms"]) >= {"energy_J", "root_My_DEL_Nm", "tower_fa_DEL_Nm", "speed_penalty"}
    assert all(np.isfinite(float(x)) for x in jax.tree_util.tree_leaves(g))
    assert float(aux["parts"]["constraint:energy_J"]) > 0
    # a minibatch standing for 3 × its cases: the energy (a sum over the cases) × 3, the rest as is
    _, aux3 = eqx.filter_jit(obj)(params, static, cases, None, 3.0)
    for k, v in aux["terms"].items():
        assert float(aux3["terms"][k]) == pytest.approx(float(v) * (3.0 if k == "energy_J" else 1.0), rel=1e-12)


def test_harpy_tune_rejects_bad_config(tmp_path):
    from harpy_jax.tune.config import read_tune_config

    p = tmp_path / "t.toml"
    p.write_text('[objective]\nweights = {no_such_term = 1.0}\n')
    with pytest.raises(hj.InputError):
        read_tune_config(p)
    p.write_text('unknown_key = 1\n')
    with pytest.raises(hj.InputError):
        read_tune_config(p)
    p.write_text('[optimizer]\nschedule = "linear"\n')
    with pytest.raises(hj.InputError, match="optimizer.schedule"):
        read_tune_config(p)
    p.write_text('[optimizer]\nparametrisation = "log"\nschedule = "cosine"\nfinal_lr = 0.05\n')
    cfg = read_tune_config(p)
    assert (cfg.parametrisation, cfg.schedule, cfg.final_lr) == ("log", "cosine", 0.05)
    p.write_text('[optimizer]\nvariance_reduction = "svrg"\n')
    with pytest.raises(hj.InputError, match="optimizer.variance_reduction"):
        read_tune_config(p)
    p.write_text('[optimizer]\naverage = 1.0\n')
    with pytest.raises(hj.InputError, match="optimizer.average"):
        read_tune_config(p)
    p.write_text('[optimizer]\nvariance_reduction = "saga"\naverage = 0.5\noptimizer = "sgd"\n')
    cfg = read_tune_config(p)
    assert (cfg.variance_reduction, cfg.average, cfg.optimizer) == ("saga", 0.5, "sgd")
    p.write_text('[optimizer]\nresult = "first"\n')
    with pytest.raises(hj.InputError, match="optimizer.result"):
        read_tune_config(p)
    p.write_text('[optimizer]\nresult = "last"\n')
    assert read_tune_config(p).result == "last"


def test_example_tune_config_reads():
    from pathlib import Path

    from harpy_jax.tune.config import read_tune_config

    cfg = read_tune_config(Path(__file__).resolve().parents[1] / "experiments/configs/tune_pitch_small.toml")
    assert cfg.params == ["controller.pitch_kp", "controller.pitch_ki"]
    assert cfg.method == "augmented_lagrangian" and cfg.batch == 2


@pytest.mark.slow
def test_harpy_tune_cli_runs_and_writes_log_plot_result(tmp_path):
    """`harpy tune` on a tiny configuration: the log has one line per iteration, the objective of
    the batch is finite, the plot and the result exist and the held-out terms are reported."""
    from harpy_jax.cli import main

    p = tmp_path / "t.toml"
    p.write_text(
        'n_sections = 5\nduration = 2.0\nspinup = 0.5\ndt = 0.05\nout = "%s"\n'
        '[wind]\nspeeds = [15.0]\ntrain_seeds = [1, 2]\nheldout_seeds = [9]\nny = 4\n'
        '[objective]\nweights = {speed_penalty = 1.0, root_My_DEL_Nm = 1.0}\n'
        '[optimizer]\niterations = 2\nbatch = 1\n' % (tmp_path / "out")
    )
    assert main(["tune", str(p)]) == 0
    lines = (tmp_path / "out" / "log.jsonl").read_text().splitlines()
    assert len(lines) == 3
    entries = [json.loads(s) for s in lines]
    assert all(np.isfinite(e["objective"]) for e in entries)
    assert (tmp_path / "out" / "convergence.png").stat().st_size > 1000
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert set(res["heldout_tuned"]) >= {"energy_J", "root_My_DEL_Nm", "speed_penalty"}


# -- the optax loop (descend) on a problem with a known optimum: no simulation, a few seconds --
# Four "cases" i with targets a_i (log factors on three parameters): J(p) = mean_i Σ_j (log p_j/p0_j − a_ij)²
# has its minimum at the geometric mean of the targets, p*_j = p0_j exp(mean_i a_ij) (least squares
# in log p), unless a bound binds: the third parameter's optimum (×8.4) lies beyond the upper bound
# ×5, so there p* = 5 p0 and J* gains mean_i (log 5 − a_i3)².
_A = np.log(np.array([[3.0, 0.25, 9.0], [4.0, 0.35, 7.0], [2.5, 0.3, 8.0], [3.2, 0.28, 10.0]]))
_P0 = np.array([1.0, 2.0, 5.0])
_KEYS = ("pitch_kp", "pitch_ki", "torque_kp")


def _analytic_problem():
    from harpy_jax.tune.optimize import _params_of

    def loss(p, idx):
        a = jnp.asarray(_A) if idx is None else jnp.asarray(_A)[idx]
        lp = jnp.log(jnp.stack([p[k] for k in _KEYS]) / jnp.asarray(_P0))
        return jnp.mean(jnp.sum((lp[None, :] - a) ** 2, axis=1))

    @jax.jit
    def vg(x, ref, log_flag, idx, lam):
        v, g = jax.value_and_grad(lambda x: loss(_params_of(x, ref, log_flag), idx))(x)
        return (v, {}), g

    value = jax.jit(lambda x, ref, log_flag, lam: (loss(_params_of(x, ref, log_flag), None), {}))
    p0 = {k: jnp.asarray(v) for k, v in zip(_KEYS, _P0)}
    opt = _P0 * np.exp(_A.mean(axis=0))
    j_star = _A[:, 0].var() + _A[:, 1].var() + np.mean((np.log(5.0) - _A[:, 2]) ** 2)
    return p0, vg, value, opt, j_star


def test_descend_log_parametrisation_cosine_schedule_reaches_known_optimum():
    """Full batch, log-parametrised adam, rate 0.3 decayed (cosine) to 0.003: the geometric-mean
    optimum within 2 % (adam's last steps and momentum), the bound exactly where it binds. The
    relative parametrisation at experiment 005's former constant rate 0.08 has not reached the
    bound (×5 from ×1 takes ≥ 50 steps of ≤ 0.08) and is ≥ 0.1 above J* after the same iterations."""
    from harpy_jax.tune.optimize import _rate, descend

    p0, vg, value, opt, j_star = _analytic_problem()
    res = descend(p0, vg, 4, value=value, iterations=60, parametrisation="log", schedule="cosine", final_lr=0.01,
                  learning_rates={"pitch": 0.3, "torque": 0.3})
    assert res.n_simulations == 61 * 4 and res.n_monitor_simulations == 0
    assert float(res.params["pitch_kp"]) == pytest.approx(opt[0], rel=2e-2)
    assert float(res.params["pitch_ki"]) == pytest.approx(opt[1], rel=2e-2)
    assert float(res.params["torque_kp"]) == pytest.approx(5.0 * _P0[2], rel=1e-12)  # projected onto ×5
    assert min(v for _, v in res.evaluations) == pytest.approx(j_star, abs=5e-4)
    assert all(h["relative"]["['torque_kp']"] <= 5.0 + 1e-12 for h in res.history)
    old = descend(p0, vg, 4, value=value, iterations=60, learning_rates={"pitch": 0.08, "torque": 0.08})
    assert float(old.params["torque_kp"]) < 4.5 * _P0[2] and min(v for _, v in old.evaluations) > j_star + 0.1
    # the schedules start at the rate and end at final_lr × the rate at the last step
    for kind in ("cosine", "exponential"):
        r = _rate(0.3, kind, 60, 0.01)
        assert float(r(0)) == pytest.approx(0.3) and float(r(59)) == pytest.approx(0.003)


def test_descend_minibatch_monitor_counts_and_optimum():
    """One case per step (4 × the steps of the full batch for the same simulations); the
    full-set objective is a monitor whose simulations are counted apart. A single case's gradient
    pulls towards its own target (spread ±25 % in log p); with the rate decayed (0.2 → 0.002) the
    iterates average that out: the optimum within 2 %, as the full batch."""
    from harpy_jax.tune.optimize import descend

    p0, vg, value, opt, j_star = _analytic_problem()
    res = descend(p0, vg, 4, value=value, iterations=60, batch=1, eval_every=1, parametrisation="log",
                  schedule="cosine", final_lr=0.01, learning_rates={"pitch": 0.2, "torque": 0.2})
    assert res.n_simulations == 61 and res.n_monitor_simulations == 61 * 4
    assert [h["simulations"] for h in res.history] == list(range(1, 62))
    assert all(len(h["batch"]) == 1 and h["full_objective"] is not None for h in res.history)
    assert float(res.params["pitch_kp"]) == pytest.approx(opt[0], rel=2e-2)
    assert float(res.params["pitch_ki"]) == pytest.approx(opt[1], rel=2e-2)
    assert min(v for _, v in res.evaluations) == pytest.approx(j_star, abs=5e-4)
    # without a monitor the result is the last iterate
    last = descend(p0, vg, 4, iterations=5, batch=1, parametrisation="log", learning_rates={"pitch": 0.3, "torque": 0.3})
    assert last.n_monitor_simulations == 0 and not last.evaluations
    assert float(last.params["pitch_kp"]) == pytest.approx(last.history[-1]["params"]["['pitch_kp']"], rel=1e-14)
    # with a monitor, result="last" is still the last iterate (the monitor only reports), "best" the
    # monitored minimum; at a constant rate the single-case steps wander, so the two differ
    kw = dict(iterations=20, batch=1, eval_every=1, parametrisation="log", learning_rates={"pitch": 0.3, "torque": 0.3})
    best = descend(p0, vg, 4, value=value, **kw)
    fin = descend(p0, vg, 4, value=value, result="last", **kw)
    assert [h["params"] for h in fin.history] == [h["params"] for h in best.history]
    assert fin.n_simulations == best.n_simulations == 21 and fin.n_monitor_simulations == 21 * 4
    i_min = int(np.argmin([v for _, v in best.evaluations]))
    assert i_min < 20 and best.evaluations[-1][1] > best.evaluations[i_min][1] + 0.1
    for k in _KEYS:
        assert float(fin.params[k]) == pytest.approx(fin.history[-1]["params"][f"['{k}']"], rel=1e-14)
        assert float(best.params[k]) == pytest.approx(best.history[i_min]["params"][f"['{k}']"], rel=1e-14)


def test_descend_rejects_bad_options():
    from harpy_jax.tune.optimize import descend

    p0, vg, value, _, _ = _analytic_problem()
    with pytest.raises(hj.InputError, match="parametrisation"):
        descend(p0, vg, 4, parametrisation="logarithmic")
    with pytest.raises(hj.InputError, match="schedule"):
        descend(p0, vg, 4, schedule="linear")
    with pytest.raises(hj.InputError, match="result"):
        descend(p0, vg, 4, result="first")
    with pytest.raises(hj.InputError, match="non-zero start"):
        descend({**p0, "pitch_kp": jnp.asarray(0.0)}, vg, 4, parametrisation="log")


def test_pool_terms_equals_the_terms_of_the_cases_together(tiny):
    """The training set's terms from each case's own (the table the variance-reduced loop keeps)
    equal the terms of the cases simulated together, to rounding (reference: :func:`terms_of` on
    the stacked channels — one pooled rainflow count, one smooth max over all samples); with only
    some entries known, the terms of those cases, the energy (a sum) × n / known."""
    from harpy_jax.tune.objective import TERMS, pool_terms, terms_of

    tb, model = tiny
    plant = Plant.make(model, appendix_d_controller(tb))
    n, nt = 3, 400
    cases = steady_cases(tb, [9.0, 11.0, 13.0], 0.9, 0.0, nt, spinup_steps=40)
    rng = np.random.default_rng(7)
    walk = lambda scale, off, *shape: off + scale * np.cumsum(rng.normal(size=(n, nt) + shape), axis=1)  # noqa: E731
    outs = {"rotor_speed": walk(0.003, 0.95), "electrical_power": walk(2e4, 9e6),
            "root_mx": walk(2e5, 3e7, 3) * np.array([1.0, 1.3, 0.7])[:, None, None],
            "tower_top_y": walk(0.004, 0.5), "pitch": walk(0.002, 0.1)}
    outs = {k: jnp.asarray(v) for k, v in outs.items()}
    together = terms_of(outs, plant, cases)
    one = [terms_of({k: v[i:i + 1] for k, v in outs.items()}, plant, cases) for i in range(n)]
    table = {k: jnp.stack([o[k] for o in one]) for k in TERMS}
    pooled = pool_terms(table, jnp.ones(n), plant)
    assert set(pooled) == set(TERMS)
    for k in TERMS:
        assert float(pooled[k]) == pytest.approx(float(together[k]), rel=1e-11), k
    # the pooled DEL is not the mean of the cases' (m = 10 weights the largest)
    assert float(pooled["root_My_DEL_Nm"]) > float(jnp.mean(table["root_My_DEL_Nm"])) * 1.01
    sub = terms_of({k: v[jnp.asarray([0, 2])] for k, v in outs.items()}, plant, cases)
    part = pool_terms(table, jnp.asarray([1.0, 0.0, 1.0]), plant)
    for k in TERMS:
        assert float(part[k]) == pytest.approx(float(sub[k]) * (1.5 if k == "energy_J" else 1.0), rel=1e-11), k


def _analytic_cases():
    """The analytic problem as a finite sum for the variance-reduced loop: case i's statistic is
    its own loss f_i, the objective their mean (pooled from the table with case i's fresh)."""
    from harpy_jax.tune.optimize import _params_of

    def f_i(p, i):
        lp = jnp.log(jnp.stack([p[k] for k in _KEYS]) / jnp.asarray(_P0))
        return jnp.sum((lp - jnp.asarray(_A)[i]) ** 2)

    @jax.jit
    def case_vg(x, ref, log_flag, i, table, mask, lam):
        def pooled(x):
            fi = f_i(_params_of(x, ref, log_flag), i)
            m = mask.at[i].set(1.0)
            return jnp.sum(m * table.at[i].set(fi)) / jnp.sum(m), fi

        (v, fi), g = jax.value_and_grad(pooled, has_aux=True)(x)
        return (v, {"stats": fi}), g

    return case_vg


def test_saga_reaches_the_finite_sum_optimum_where_sgd_stalls():
    """Plain SGD on log p, one case per step, constant rate 0.1: each case's gradient pulls towards
    its own target, so the iterates wander around the optimum (an AR(1) in y = log p: variance
    ≈ 0.1²·4 σ²/(1 − 0.8²), σ the targets' spread) and J − J* stays ~1e-3 (1.2e-3 after 300
    steps). SAGA and SAG at the same rate and steps (the loss is 2-smooth, 2-strongly convex; rate
    0.1 < 1/(3L)) converge linearly to the full-batch optimum, the projected one where the bound
    binds: J − J* < 1e-9 (measured ≤ 6e-17: rounding; 1e-12 after 100 steps). Reference: the
    closed-form optimum (geometric mean of the targets, the third parameter at its bound)."""
    from harpy_jax.tune.optimize import descend

    p0, vg, value, opt, j_star = _analytic_problem()
    case_vg = _analytic_cases()
    kw = dict(iterations=300, batch=1, eval_every=300, parametrisation="log", optimizer="sgd",
              learning_rates={"pitch": 0.1, "torque": 0.1})
    sgd = descend(p0, vg, 4, value=value, **kw)
    gap_sgd = sgd.evaluations[-1][1] - j_star
    assert gap_sgd > 1e-4
    for method in ("saga", "sag"):
        r = descend(p0, vg, 4, value=value, variance_reduction=method, case_value_and_grad=case_vg,
                    case_stats0=jnp.asarray(0.0), **kw)
        assert r.n_simulations == 301 and r.n_monitor_simulations == 2 * 4
        assert r.evaluations[-1][1] - j_star < 1e-9, method
        assert float(r.params["pitch_kp"]) == pytest.approx(opt[0], rel=1e-6)
        assert float(r.params["pitch_ki"]) == pytest.approx(opt[1], rel=1e-6)
        assert float(r.params["torque_kp"]) == pytest.approx(5.0 * _P0[2], rel=1e-12)
        # the table's value is the full objective once every entry is recent
        assert r.history[-1]["objective"] == pytest.approx(j_star, abs=1e-8)
    # with the rate 0 the first pass fills the table at x0: its mean is the full gradient there
    still = descend(p0, vg, 4, value=value, iterations=4, variance_reduction="saga", case_value_and_grad=case_vg,
                    case_stats0=jnp.asarray(0.0), parametrisation="log", optimizer="sgd",
                    learning_rates={"pitch": 0.0, "torque": 0.0})
    (_, _), g_full = vg(jax.tree_util.tree_map(jnp.zeros_like, p0), p0, jnp.asarray(True), None, None)
    for name, k in zip(("['pitch_kp']", "['pitch_ki']", "['torque_kp']"), _KEYS):
        assert still.history[3]["direction"][name] == pytest.approx(float(g_full[k]), rel=1e-12)
    assert [len(set(sum((h["batch"] for h in still.history[:4]), [])))] == [4]  # the first pass: each case once


@pytest.mark.slow
def test_case_contributions_sum_to_the_full_gradient(tiny):
    """The variance-reduced loop's per-case function on the closed loop: with the table holding
    every case's terms at x, its value is the objective of all cases simulated together and the
    cases' contributions sum to that objective's gradient (reference: ``_value_and_grad`` on all
    cases; the pooled DEL, the energy constraint's penalty and the smooth maxima composed exactly)."""
    from harpy_jax.tune.objective import TERMS
    from harpy_jax.tune.optimize import _CASE_VALUE_AND_GRAD, _VALUE_AND_GRAD, _ByIdentity

    _value_and_grad, _case_value_and_grad = _VALUE_AND_GRAD["reverse"], _CASE_VALUE_AND_GRAD["reverse"]

    tb, model = tiny
    plant = Plant.make(model, appendix_d_controller(tb))
    cases = steady_cases(tb, [12.0, 14.0], float(tb.controller.rated_rotor_speed), math.radians(4.0), 15,
                         spinup_steps=3)
    spec = ObjectiveSpec(weights={"speed_penalty": 1.0, "root_My_DEL_Nm": 1.0, "max_rotor_speed_rpm": 1.0},
                         scales={"root_My_DEL_Nm": 1e6, "max_rotor_speed_rpm": 10.0},
                         constraints=(Constraint("energy_J", 1e12, "ge"),), rho=10.0)
    params, static = eqx.partition(plant, filter_spec(plant, lambda p: (p.controller.pitch_kp, p.controller.torque_kp)))
    ref = jax.tree_util.tree_map(lambda v: v, params)
    x = jax.tree_util.tree_map(lambda v: jnp.asarray(0.1), params)  # log factors e^0.1
    key, flag, lam = _ByIdentity(spec), jnp.asarray(True), spec.initial_multipliers()
    (v_full, aux_full), g_full = _value_and_grad(x, ref, flag, key, static, cases, lam)
    per = [eqx.filter_jit(evaluate_terms)(eqx.combine(jax.tree_util.tree_map(lambda r: r * np.exp(0.1), ref), static),
                                          cases.take([i])) for i in range(2)]
    table = {k: jnp.stack([p_[k] for p_ in per]) for k in TERMS}
    ones = jnp.ones(2)
    total = None
    for i in range(2):
        (v, aux), g = _case_value_and_grad(x, ref, flag, key, static, cases, jnp.asarray(i), table, ones, lam)
        assert float(v) == pytest.approx(float(v_full), rel=1e-10)
        total = g if total is None else jax.tree_util.tree_map(jnp.add, total, g)
    assert float(aux_full["parts"]["constraint:energy_J"]) > 0
    for a, b in zip(jax.tree_util.tree_leaves(total), jax.tree_util.tree_leaves(g_full)):
        assert float(a) == pytest.approx(float(b), rel=1e-8)
        assert abs(float(b)) > 0


# -- gradient modes (harpy_jax.tune.gradient): forward mode against reverse mode and central differences --
def test_forward_mode_handles_array_leaves_and_equals_reverse():
    """Forward mode on a pytree of a scalar and arrays (ravel_pytree, basis tangents) against
    reverse mode and the closed-form gradient of f = Σ a² b + c · sin(a₀) (aux passed through)."""
    from harpy_jax.tune.gradient import value_and_grad

    def f(p, w):
        val = jnp.sum(p["a"] ** 2) * p["b"] + jnp.sum(p["c"]) * jnp.sin(p["a"][0]) * w
        return val, {"half": 0.5 * val}

    p = {"a": jnp.asarray([0.3, -1.2, 2.0]), "b": jnp.asarray(1.7), "c": jnp.asarray([[0.5, 1.5]])}
    (vf, af), gf = jax.jit(value_and_grad(f, "forward", has_aux=True))(p, 2.0)
    (vr, _), gr = jax.jit(value_and_grad(f, "reverse", has_aux=True))(p, 2.0)
    a, b, c = np.asarray(p["a"]), 1.7, np.asarray(p["c"])
    exact = {"a": 2 * a * b + np.array([c.sum() * math.cos(a[0]) * 2.0, 0.0, 0.0]),
             "b": np.sum(a**2), "c": np.full((1, 2), math.sin(a[0]) * 2.0)}
    assert float(vf) == pytest.approx(float(vr), rel=1e-15) and float(af["half"]) == pytest.approx(0.5 * float(vr))
    for k in exact:
        assert np.shape(gf[k]) == np.shape(p[k])
        np.testing.assert_allclose(np.asarray(gf[k]), exact[k], rtol=1e-13)
        np.testing.assert_allclose(np.asarray(gf[k]), np.asarray(gr[k]), rtol=1e-13)


def test_pooled_del_derivative_forward_mode_and_vmap_of_it():
    """The DEL's host rainflow callback under jvp (vmapped tangents) and under vmap of that (a
    batch of parameters: the callback's batched input, vmap_method): the same derivatives as
    reverse mode, cycles held fixed; and against central differences (cycles unchanged by ±h)."""
    from harpy_jax.tune.gradient import value_and_grad

    rng = np.random.default_rng(5)
    base = jnp.asarray(np.cumsum(rng.normal(size=(2, 200)), axis=1))
    t = jnp.linspace(0.0, 1.0, 200)

    def f(th):  # a signal that moves with three parameters, the turning points kept
        sig = th[0] * base + th[1] * jnp.sin(3.0 * t)[None, :] + th[2] * base**2 / 10.0
        return del_1hz_pooled(sig, 10.0, 0.1) + del_1hz_pooled(sig, 4.0, 0.1)

    th = jnp.asarray([1.0, 0.3, 0.05])
    vf, gf = jax.jit(value_and_grad(f, "forward"))(th)
    vr, gr = jax.jit(value_and_grad(f, "reverse"))(th)
    assert float(vf) == pytest.approx(float(vr), rel=1e-14)
    np.testing.assert_allclose(np.asarray(gf), np.asarray(gr), rtol=1e-12)
    h = 1e-6
    fd = [(float(f(th.at[i].add(h))) - float(f(th.at[i].add(-h)))) / (2 * h) for i in range(3)]
    np.testing.assert_allclose(np.asarray(gf), fd, rtol=1e-4)
    batch = jnp.stack([th, th * 1.1])
    vb, gb = jax.jit(jax.vmap(value_and_grad(f, "forward")))(batch)
    vrb, grb = jax.jit(jax.vmap(value_and_grad(f, "reverse")))(batch)
    np.testing.assert_allclose(np.asarray(gb), np.asarray(grb), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(gb[0]), np.asarray(gf), rtol=1e-12)
    assert np.all(np.isfinite(np.asarray(gb)))


def test_gradient_mode_auto_threshold_and_bad_value(tmp_path):
    from harpy_jax.tune.config import read_tune_config
    from harpy_jax.tune.gradient import FORWARD_MAX_PARAMS, resolve_mode

    assert resolve_mode("auto", (jnp.zeros(()), jnp.zeros((FORWARD_MAX_PARAMS - 1,)))) == "forward"
    assert resolve_mode("auto", {"chord": jnp.zeros((FORWARD_MAX_PARAMS + 1,))}) == "reverse"
    assert resolve_mode("reverse", jnp.zeros(())) == "reverse"
    with pytest.raises(hj.InputError, match="gradient"):
        resolve_mode("backward", jnp.zeros(()))
    p = tmp_path / "t.toml"
    p.write_text('[optimizer]\ngradient = "backward"\n')
    with pytest.raises(hj.InputError, match=r"t\.toml: field 'optimizer\.gradient'"):
        read_tune_config(p)
    p.write_text('[optimizer]\ngradient = "forward"\n')
    assert read_tune_config(p).gradient == "forward"
    assert read_tune_config(tmp_path / "t.toml").gradient == "forward"
    p.write_text('name = "x"\n')
    assert read_tune_config(p).gradient == "auto"


@pytest.mark.slow
def test_forward_equals_reverse_and_central_difference_closed_loop_turbulent(tiny):
    """(160 s on the loaded 2-core machine: three compilations of the closed loop.) The tuning engine's value and gradient (optimize._VALUE_AND_GRAD) of a closed-loop turbulent
    objective (DELs through the host rainflow, speed penalty, smooth maximum, an active energy
    constraint) by forward mode and by reverse mode: equal to 1e-10; both against the central
    difference of the objective (h = 1e-5 relative, 1e-4 relative)."""
    from harpy_jax.tune.cases import turbulent_cases
    from harpy_jax.tune.optimize import _VALUE_AND_GRAD, _ByIdentity, _loss

    tb, model = tiny
    plant = Plant.make(model, appendix_d_controller(tb))
    cases = turbulent_cases(tb, [16.0], [3], duration=1.0, dt=0.05, spinup=0.2, ny=4, nz=4, segment=5)
    spec = ObjectiveSpec(weights={"root_My_DEL_Nm": 1.0, "tower_fa_DEL_Nm": 1.0, "speed_penalty": 1.0,
                                  "max_rotor_speed_rpm": 1.0},
                         scales={"root_My_DEL_Nm": 1e6, "tower_fa_DEL_Nm": 1e6, "speed_penalty": 1e-4,
                                 "max_rotor_speed_rpm": 10.0},
                         constraints=(Constraint("energy_J", 1e9, "ge"),), rho=10.0)
    params, static = eqx.partition(plant, filter_spec(plant, lambda p: (p.controller.pitch_kp, p.controller.pitch_ki)))
    x = jax.tree_util.tree_map(lambda v: jnp.asarray(1.0), params)
    args = (params, jnp.asarray(False), _ByIdentity(spec), static, cases, spec.initial_multipliers())
    (vf, auxf), gf = _VALUE_AND_GRAD["forward"](x, *args)
    (vr, _), gr = _VALUE_AND_GRAD["reverse"](x, *args)
    assert float(auxf["parts"]["constraint:energy_J"]) > 0
    assert float(vf) == pytest.approx(float(vr), rel=1e-13)
    gf, gr = (np.asarray(jax.tree_util.tree_leaves(g), float) for g in (gf, gr))
    np.testing.assert_allclose(gf, gr, rtol=1e-10)
    assert np.all(np.isfinite(gf)) and np.all(np.abs(gf) > 0)
    h = 1e-5
    leaves, treedef = jax.tree_util.tree_flatten(x)
    for i in range(len(leaves)):
        shifted = lambda s: jax.tree_util.tree_unflatten(  # noqa: E731
            treedef, [v + s if j == i else v for j, v in enumerate(leaves)])
        fd = (float(_loss(shifted(h), *args)[0]) - float(_loss(shifted(-h), *args)[0])) / (2 * h)
        assert gf[i] == pytest.approx(fd, rel=1e-4)
