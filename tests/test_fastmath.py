"""The vectorised arithmetic of the per-section hot path gives the numbers of the library forms.

* :func:`harpy_jax._fastmath.atan2` and :func:`~harpy_jax._fastmath.arccos` (Cephes' atan as
  plain arithmetic) against NumPy's C library ``arctan2`` / ``arccos``: within 1 and 2 units in
  the last place over random arguments spanning 16 decades and the special values (signed zeros,
  infinities, the axes); their derivatives against JAX's own rules for ``jnp.arctan2`` /
  ``jnp.arccos``.
* A short simulation with them (and the shear as exp(α log(h/h_ref)), the modal forces as one
  matrix product) against the same simulation with the former forms (``jnp.arctan2``,
  ``jnp.arccos``, ``**``, the broadcast product and sum, frozen below): every channel, spanwise
  array and state to 1e-12 of its magnitude — one right-hand side (rigid, default run), short
  runs rigid and flexible (slow).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from harpy_jax import _fastmath as fm
from harpy_jax.sim import model as sm
from harpy_jax.sim.case import thesis_case
from harpy_jax.sim.simulate import build, with_sections
from test_step_outputs import _zero_induction_state


def _ulp(a, b):
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(b), np.finfo(b.dtype).tiny))


def _atan2_args(dtype):
    rng = np.random.default_rng(0)
    n = 20000
    y = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    x = rng.standard_normal(n) * 10.0 ** rng.uniform(-8, 8, n)
    sy = [0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 1.0, -1.0, np.inf, -np.inf, 2.0, 1.0, 1.0, 1e-30]
    sx = [1.0, 1.0, -1.0, -1.0, 0.0, 0.0, -0.0, -0.0, 1.0, -1.0, 2.0, 0.66, 2.4142135623730951, -1e-30]
    return np.concatenate([y, sy]).astype(dtype), np.concatenate([x, sx]).astype(dtype)


@pytest.mark.parametrize("dtype, max_ulp", [(np.float64, 1.0), (np.float32, 2.0)])
def test_atan2_matches_the_c_library(dtype, max_ulp):
    y, x = _atan2_args(dtype)
    got = np.asarray(jax.jit(fm.atan2)(y, x))  # float32 inputs stay float32 (weak constants)
    want = np.arctan2(y, x)
    assert got.dtype == dtype
    assert np.max(_ulp(got, want)) <= max_ulp
    # the signs of zero and the quadrants of the special values exactly
    np.testing.assert_array_equal(np.signbit(got[-14:]), np.signbit(want[-14:]))
    assert np.all(np.isfinite(got))


def test_arccos_matches_the_c_library():
    rng = np.random.default_rng(1)
    u = np.concatenate([rng.uniform(-1.0, 1.0, 20000), np.exp(-rng.uniform(0.0, 40.0, 2000)),
                        [1.0, -1.0, 0.0, -0.0, np.nextafter(1.0, 0.0), np.exp(-16 * 2.2e-16)]])
    got = np.asarray(jax.jit(fm.arccos)(u))
    want = np.arccos(u)
    assert np.max(np.abs(got - want)) <= 4.5e-16  # 2 ulp of π/2…π
    assert np.max(_ulp(got, want)) <= 2.0
    assert np.isnan(np.asarray(fm.arccos(jnp.asarray([1.5])))[0])


def test_derivatives_are_those_of_jax_rules():
    y, x = _atan2_args(np.float64)
    ok = np.isfinite(y) & np.isfinite(x) & ((x != 0) | (y != 0))
    y, x = jnp.asarray(y[ok]), jnp.asarray(x[ok])
    g = jax.vmap(jax.grad(fm.atan2, argnums=(0, 1)))(y, x)
    h = jax.vmap(jax.grad(jnp.arctan2, argnums=(0, 1)))(y, x)
    for a, b in zip(g, h):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-15, atol=0)
    u = jnp.asarray(np.random.default_rng(2).uniform(-0.999, 0.999, 5000))
    np.testing.assert_allclose(np.asarray(jax.vmap(jax.grad(fm.arccos))(u)),
                               np.asarray(jax.vmap(jax.grad(jnp.arccos))(u)), rtol=2e-15, atol=0)
    # second derivatives through the custom rules (the solvers linearise the evaluation)
    d2 = jax.grad(jax.grad(fm.atan2))(0.3, -0.7)
    np.testing.assert_allclose(float(d2), float(jax.grad(jax.grad(jnp.arctan2))(0.3, -0.7)), rtol=1e-14)


# --- the former forms, frozen (before the speed3 work) ----------------------------------------

def _old_shear_velocity(self, x0, t):
    from harpy_jax.wind.uniform import _direction

    height = -x0[..., 2]
    above = height > 1e-3
    safe_h = jnp.where(above, height, self.ref_height)
    factor = jnp.where(above, (safe_h / self.ref_height) ** self.exponent, 0.0)
    u = self.speed * _direction(jnp.asarray(self.yaw, dtype=jnp.result_type(float)))
    return factor[..., None] * jnp.broadcast_to(u, x0.shape)


def _old_aero(self, f4):
    return jnp.sum(f4[:, :, :, None] * self.aero_weights[None, :, None, :], axis=1)


def _run(model, op, n, equilibrium):
    s0 = eqx.filter_jit(sm.initial_state)(model, op) if equilibrium else _zero_induction_state(model)
    run = eqx.filter_jit(lambda m, s, o: jax.lax.scan(lambda c, _: sm.step(m, c, o), s, None, length=n))
    return run(model, s0, op)


def _compare(model, op, monkeypatch, n=15, equilibrium=True):
    from harpy_jax.aero import bem_core, unsteady_bem
    from harpy_jax.sim.structure import FlexibleKinematics
    from harpy_jax.wind.uniform import PowerLawShear

    new_state, (new_out, new_span) = _run(model, op, n, equilibrium)
    with monkeypatch.context() as mp:
        mp.setattr(unsteady_bem, "atan2", jnp.arctan2)
        mp.setattr(bem_core, "arccos", jnp.arccos)
        mp.setattr(PowerLawShear, "velocity", _old_shear_velocity)
        mp.setattr(FlexibleKinematics, "_aero", _old_aero)
        old_state, (old_out, old_span) = _run(model, op, n, equilibrium)
    pairs = [(f"out.{k}", new_out[k], old_out[k]) for k in old_out]
    pairs += [(f"span.{k}", new_span[k], old_span[k]) for k in old_span]
    pairs += [(f"state{jax.tree_util.keystr(p)}", a, b) for (p, a), b in
              zip(jax.tree_util.tree_leaves_with_path(new_state), jax.tree_util.tree_leaves(old_state))]
    worst = 0.0
    for name, a, b in pairs:
        a, b = np.asarray(a), np.asarray(b)
        scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=name)
        if b.size:
            worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    # the run moved, and the two forms are not the same program (they differ in the last bits)
    assert np.ptp(np.asarray(new_out["aero_power"])) > 0
    return worst


@pytest.fixture(scope="module")
def small():
    import harpy_jax as hj

    return with_sections(hj.load_turbine("dtu_10mw"), 7)


def test_vectorised_forms_same_rhs_rigid(small, monkeypatch):
    """One right-hand side (rigid, case 2.0's sheared wind, zero induction at ψ = 0.3): the same
    state derivative (induction and stall rates: φ, α, Prandtl's F, the shear) with the former
    forms."""
    from harpy_jax.aero import bem_core, unsteady_bem
    from harpy_jax.wind.uniform import PowerLawShear

    model, op = build(small, thesis_case("2.0", duration=0.3, flexible=False))
    state = dataclasses.replace(_zero_induction_state(model), azimuth=jnp.asarray(0.3))
    rhs = lambda m, s, o: sm.rates(m, s, o, outputs=False)  # noqa: E731
    new = eqx.filter_jit(rhs)(model, state, op)
    with monkeypatch.context() as mp:
        mp.setattr(unsteady_bem, "atan2", jnp.arctan2)
        mp.setattr(bem_core, "arccos", jnp.arccos)
        mp.setattr(PowerLawShear, "velocity", _old_shear_velocity)
        old = eqx.filter_jit(lambda m, s, o: rhs(m, s, o))(model, state, op)
    leaves_new, leaves_old = jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(old)
    assert len(leaves_new) == len(leaves_old)
    for a, b in zip(leaves_new, leaves_old):
        a, b = np.asarray(a), np.asarray(b)
        scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale)
    assert float(jnp.max(jnp.abs(new.inflow.w))) > 0.1  # the induction moves


@pytest.mark.slow
def test_vectorised_forms_same_run_rigid(small, monkeypatch):
    """Rigid, sheared (case 2.0's wind), stage scan, from zero induction."""
    model, op = build(small, thesis_case("2.0", duration=0.3, flexible=False))
    _compare(dataclasses.replace(model, unroll_stages=False), op, monkeypatch, n=10, equilibrium=False)


@pytest.mark.slow
def test_vectorised_forms_same_run_flexible(small, monkeypatch):
    """Flexible with torsion (case 2.0), the modal forces as one matrix product."""
    model, op = build(small, thesis_case("2.0", duration=0.3, flexible=True))
    _compare(model, op, monkeypatch)
