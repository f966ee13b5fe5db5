"""The RK4 step computes the output channels once (first stage) and the derivative alone in the
other three stages; its channels, spanwise arrays and states are those of the step before that
change, which computed the channels in all four stages and kept the first stage's
(:func:`_reference_step` below, a frozen copy of that step; its stage scan is also the
``SimModel.scan_outputs = "all"`` form, kept for reverse-mode programs). Rigid with both stage forms (default run),
flexible and free rotor (slow); every value to 1e-12 of its channel's magnitude."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from harpy_jax.sim import model as sm
from harpy_jax.sim.case import thesis_case
from harpy_jax.sim.simulate import build, with_sections


def _reference_step(model, state, op):
    """``harpy_jax.sim.model.step`` as it was before the outputs were computed once per step."""
    dt = model.dt
    cmd = None
    if op.control is not None:
        loop = op.control
        lstate = loop.measured(state.control, state.rotor_speed)
        cmd, lstate = loop.sample(lstate, state.t, jnp.asarray(dt, state.t.dtype))
        state = dataclasses.replace(state, control=None)
    if model.unroll_stages:
        k1, out, span = sm.rates(model, state, op, cmd)
        k2, _, _ = sm.rates(model, sm._axpy(0.5 * dt, k1, state), op, cmd)
        k3, _, _ = sm.rates(model, sm._axpy(0.5 * dt, k2, state), op, cmd)
        k4, _, _ = sm.rates(model, sm._axpy(dt, k3, state), op, cmd)
        incr = jax.tree_util.tree_map(lambda a, b, c, d: (a + 2.0 * b + 2.0 * c + d) / 6.0, k1, k2, k3, k4)
    else:
        dtype = state.azimuth.dtype
        coef = jnp.asarray([[0.0, 1.0 / 6.0], [0.5, 2.0 / 6.0], [0.5, 2.0 / 6.0], [1.0, 1.0 / 6.0]], dtype)
        zero = jax.tree_util.tree_map(jnp.zeros_like, state)

        def stage(carry, cw):
            k_prev, acc = carry
            k, o, sw = sm.rates(model, sm._axpy(cw[0] * dt, k_prev, state), op, cmd)
            return (k, sm._axpy(cw[1], k, acc)), (o, sw)

        (_, incr), (outs, spans) = jax.lax.scan(stage, (zero, zero), coef)
        out = jax.tree_util.tree_map(lambda x: x[0], outs)
        span = jax.tree_util.tree_map(lambda x: x[0], spans)
    new = sm._axpy(dt, incr, state)
    new = eqx.tree_at(lambda s: s.azimuth, new, jnp.mod(new.azimuth, 2.0 * jnp.pi))
    if op.control is not None:
        new = dataclasses.replace(new, control=lstate)
    # (added with the blade torsion, on by default for the flexible turbine: its quasi-static
    # twist is set from the first stage's loads, which both step forms compute)
    new, out = sm._settle_torsion(model, new, out)
    return new, (out, span)


def _zero_induction_state(model):
    """Zero induction, attached-flow stall states at α = 5°, undeformed and untwisted (the thesis
    code's start; cheaper to compile than the equilibrium). Shared by tests/test_fastmath.py and
    tests/test_batch_devices.py."""
    tb = model.turbine
    n_b, n_sec = tb.rotor.n_blades, tb.planform.span.shape[-1]
    z = jnp.zeros(())
    q = jnp.zeros((model.n_dof,))
    az = jnp.asarray(2.0 * np.pi * np.arange(n_b) / n_b)
    inflow = model.bem.inflow.init_state(jnp.zeros((n_b, n_sec, 3)), azimuth=az)
    stall = model.bem.stall.init_state(jnp.full((n_b, n_sec), np.radians(5.0)), model.polars)
    torsion = None if model.torsion is None else jnp.zeros((n_b, n_sec))
    return sm.SimState(t=z, azimuth=z, inflow=inflow, stall=stall, q=q, qd=q, torsion=torsion)


def _compare(model, op, n=15, equilibrium=True):
    s0 = eqx.filter_jit(sm.initial_state)(model, op) if equilibrium else _zero_induction_state(model)

    def go(step_fn):
        run = eqx.filter_jit(lambda m, s, o: jax.lax.scan(lambda c, _: step_fn(m, c, o), s, None, length=n))
        return run(model, s0, op)

    new_state, (new_out, new_span) = go(sm.step)
    old_state, (old_out, old_span) = go(_reference_step)
    assert set(new_out) == set(old_out) and set(new_span) == set(old_span)
    pairs = [(f"out.{k}", new_out[k], old_out[k]) for k in old_out]
    pairs += [(f"span.{k}", new_span[k], old_span[k]) for k in old_span]
    leaves_new = jax.tree_util.tree_leaves_with_path(new_state)
    leaves_old = jax.tree_util.tree_leaves(old_state)
    assert len(leaves_new) == len(leaves_old)
    pairs += [(f"state{jax.tree_util.keystr(p)}", a, b) for (p, a), b in zip(leaves_new, leaves_old)]
    for name, a, b in pairs:
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, name
        scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=name)
    # The run moved (a comparison of evolving channels, not of the initial values).
    assert np.ptp(np.asarray(new_out["azimuth"])) > 0.1
    assert np.ptp(np.asarray(new_out["aero_power"])) > 0
    return new_out


@pytest.fixture(scope="module")
def small():
    import harpy_jax as hj

    return with_sections(hj.load_turbine("dtu_10mw"), 7)


def test_outputs_once_per_step_rigid_stage_scan(small):
    """Rigid turbine with the stage scan (the flexible model's default), from zero induction."""
    model, op = build(small, thesis_case("1.4", duration=0.3, flexible=False))
    _compare(dataclasses.replace(model, unroll_stages=False), op, equilibrium=False)


def test_scan_outputs_all_is_the_four_stage_scan(small):
    """``scan_outputs="all"`` (the tuning plant's form: one scan body with the outputs) gives the
    same step as the frozen four-stage step."""
    model, op = build(small, thesis_case("1.4", duration=0.3, flexible=False))
    _compare(dataclasses.replace(model, unroll_stages=False, scan_outputs="all"), op, equilibrium=False)


@pytest.mark.slow
def test_outputs_once_per_step_rigid_unrolled(small):
    """Rigid turbine, unrolled stages, from the equilibrium."""
    model, op = build(small, thesis_case("1.4", duration=0.3, flexible=False))
    assert model.unroll_stages
    _compare(model, op)


@pytest.mark.slow
def test_outputs_once_per_step_flexible(small):
    """The flexible model (stage scan), prescribed rotor speed."""
    model, op = build(small, thesis_case("2.0", duration=0.3, flexible=True))
    assert not model.unroll_stages
    out = _compare(model, op)
    assert np.max(np.abs(np.asarray(out["q"][-1] - out["q"][0]))) > 0


@pytest.mark.slow
def test_outputs_once_per_step_free_rotor(small):
    """Free rotor with the DTU 10 MW controller (the stages need the shaft torque), stage scan."""
    model, op = build(small, thesis_case("2.0", duration=0.3, flexible=False, control="dtu_10mw",
                                         wind_speed=11.0))
    model = dataclasses.replace(model, unroll_stages=False)
    out = _compare(model, op)
    assert "generator_torque" in out
