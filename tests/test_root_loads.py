"""Structural blade-root moments (harpy_jax.sim.model.blade_root_moments) against analytic
references: the gravity moment of a parked blade, the centrifugal and Ω̇ moments of a rotating
coned, prebent rigid blade, the modal-stiffness moment of a free vibration, the generated
kinematics' own velocity differentiated station by station, and finite gradients.

The references are integrals over the st stations by numpy's trapezoid rule (the quadrature the
model uses, so agreement is to round-off); the blade root is on the coned blade axis at the hub
radius, z is measured from the rotor centre (frame 4), and frame 0's z points down (gravity
+z0; blade 1 at ψ = 0 points down, at ψ = π/2 along +x0).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.sim import model as sm
from harpy_jax.sim.kinematics import RigidKinematics
from harpy_jax.sim.simulate import with_sections
from harpy_jax.structure import _generated as gen
from harpy_jax.structure.integrals import ModalIntegrals, SectionModes
from harpy_jax.structure.params import StructuralParams

G = 9.81


@pytest.fixture(scope="module")
def turbine():
    return with_sections(hj.load_turbine("dtu_10mw"), 9)


def _geometry(turbine, tilt, cone):
    rotor = eqx.tree_at(lambda r: (r.tilt, r.cone), turbine.rotor, (jnp.asarray(tilt), jnp.asarray(cone)))
    return eqx.tree_at(lambda t: t.rotor, turbine, rotor)


def _model(turbine, kinematics):
    """A SimModel with only what blade_root_moments reads (turbine, kinematics)."""
    return sm.SimModel(turbine=turbine, polars=None, bem=None, kinematics=kinematics)


def _state(azimuth, q, qd):
    return sm.SimState(t=jnp.zeros(()), azimuth=jnp.asarray(azimuth), inflow=None, stall=None,
                       q=jnp.asarray(q), qd=jnp.asarray(qd))


def _inertial(model, state, omega, omega_dot, qdd):
    """The root moments of gravity and inertia alone (aerodynamic part zero), (blade, 2)."""
    zero = {"root_mx_aero": jnp.zeros((3,)), "root_my_aero": jnp.zeros((3,))}
    out = sm.blade_root_moments(model, state, zero, jnp.asarray(omega), jnp.asarray(omega_dot), jnp.asarray(qdd))
    return np.stack([np.asarray(out["root_mx"]), np.asarray(out["root_my"])], -1)


def _st(turbine):
    st = turbine.structure
    span, m = np.asarray(st.span), np.asarray(st.mass)
    y0 = np.interp(span, np.asarray(turbine.planform.span), np.asarray(turbine.planform.prebend))
    return span, m, y0, float(turbine.rotor.hub_radius)


def test_parked_rigid_blade_gravity_moment(turbine):
    """Parked (Ω = 0), no tilt or cone, blade 1 horizontal (ψ = π/2, along +x0): gravity is along
    −x4 for it, so its edgewise moment is −g ∫ m (r − r_root) dr and its flapwise moment 0; the
    other blades at ψ_b see g4 = g (−sin ψ_b, 0, cos ψ_b): M_y = −g sin ψ_b ∫ m (r − r_root) dr
    and M_x = g cos ψ_b ∫ m y0 dr (the prebend's lever arm under the axial weight)."""
    t = _geometry(turbine, 0.0, 0.0)
    span, m, y0, _ = _st(t)
    first = np.trapezoid(m * span, span)  # ∫ m (r − r_root) dr, r − r_root = span
    prebend = np.trapezoid(m * y0, span)
    model = _model(t, RigidKinematics())
    mom = _inertial(model, _state(math.pi / 2, [], []), 0.0, 0.0, [])
    psi_b = math.pi / 2 + 2 * math.pi * np.arange(3) / 3
    np.testing.assert_allclose(mom[0, 1], -G * first, rtol=1e-12)
    np.testing.assert_allclose(mom[0, 0], 0.0, atol=1e-9 * G * first)
    np.testing.assert_allclose(mom[:, 1], -G * np.sin(psi_b) * first, rtol=1e-12)
    np.testing.assert_allclose(mom[:, 0], G * np.cos(psi_b) * prebend, rtol=1e-10, atol=1e-9 * G * first)
    # The DTU 10 MW blade: 41.7 t with its centre of mass about 26 m from the root, ~10.6 MN m.
    assert 1.0e7 < G * first < 1.1e7


def test_rotating_coned_rigid_blade_centrifugal_and_spin_up_moments(turbine):
    """No gravity, no wind, cone γ, prebend y0(z), tilt (no effect without gravity). A station
    at r4 = (0, y0, z) (z from the rotor centre) is at z3 = sin γ y0 + cos γ z from the shaft axis;
    the d'Alembert force per mass −a = (−Ω̇ z3, sin γ Ω² z3, cos γ Ω² z3) in frame 4, so about the
    root (0, 0, R_h):
        M_x = Ω² ∫ m z3 (cos γ y0 − sin γ (z − R_h)) dz,   M_y = −Ω̇ ∫ m (z − R_h) z3 dz,
    the same for every blade (with y0 = 0: M_x = −Ω² sin γ cos γ ∫ m z (z − R_h) dz)."""
    cone, omega, omega_dot = math.radians(6.0), 0.9, 0.05
    t = _geometry(turbine, math.radians(5.0), cone)
    span, m, y0, hub = _st(t)
    z = hub + span
    z3 = math.sin(cone) * y0 + math.cos(cone) * z
    mx = omega**2 * np.trapezoid(m * z3 * (math.cos(cone) * y0 - math.sin(cone) * span), span)
    my = -omega_dot * np.trapezoid(m * span * z3, span)
    model = _model(t, RigidKinematics(gravity=0.0))
    for psi in (0.0, 1.3):
        mom = _inertial(model, _state(psi, [], []), omega, omega_dot, [])
        np.testing.assert_allclose(mom[:, 0], mx, rtol=1e-11)
        np.testing.assert_allclose(mom[:, 1], my, rtol=1e-11)
    # the flat blade's closed form, as a check of the expression's sign and size
    flat = -omega**2 * math.sin(cone) * math.cos(cone) * np.trapezoid(m * z * span, span)
    t0 = eqx.tree_at(lambda x: x.planform.prebend, t, jnp.zeros_like(t.planform.prebend))
    np.testing.assert_allclose(_inertial(_model(t0, RigidKinematics(gravity=0.0)), _state(0.0, [], []), omega,
                                         0.0, [])[:, 0], flat, rtol=1e-11)


def _test_flexible(turbine, gravity, active=None):
    """A flexible model with the test's own mode shapes at the st stations: flap s², edge s²,
    flap s⁴ made mass-orthogonal to the first (trapezoid weights × m, numpy), frequencies 0.6,
    0.9, 1.8 Hz. Returns (kinematics, shapes (phi_x, phi_y) at the stations, ω)."""
    span, m, y0, hub = _st(turbine)
    s = span / span[-1]
    w = np.concatenate([[0.0], np.diff(span)])
    w = 0.5 * (w + np.concatenate([np.diff(span), [0.0]])) * m
    f1 = s**2
    f3 = s**4 - np.sum(w * s**4 * f1) / np.sum(w * f1 * f1) * f1
    phi_x = np.stack([0 * s, s**2, 0 * s])
    phi_y = np.stack([f1, 0 * s, f3 / f3[-1]])
    omega = 2 * math.pi * np.asarray([0.6, 0.9, 1.8])
    pf = turbine.planform
    x0 = np.interp(span, np.asarray(pf.span), np.asarray(pf.sweep))
    integrals = ModalIntegrals.from_shapes(hub + span, m, phi_x, phi_y, omega, x0, y0)
    sections = SectionModes.from_shapes(hub + np.asarray(pf.span), hub + span, phi_x, phi_y,
                                        np.asarray(pf.sweep), np.asarray(pf.prebend))
    params = StructuralParams.from_turbine(turbine, gravity=gravity)
    params = eqx.tree_at(lambda p: p.blade_offset, params, jnp.asarray([2 * math.pi * b / 3 for b in range(3)]))
    n = 3 * gen.N_MODES + len(gen.TOWER_DOFS)
    from harpy_jax.sim.structure import FlexibleKinematics

    kin = FlexibleKinematics(params=params, integrals=integrals, sections=sections, damping=jnp.zeros((n,)),
                             active=tuple(range(n)) if active is None else active,
                             coefficients=gen.coefficients(params, integrals))
    return kin, (phi_x, phi_y), omega


def test_flexible_free_vibration_equals_modal_stiffness_moment(turbine):
    """Standstill (Ω = 0), no gravity, no wind, tower locked, any q, q̇: the generated equations
    give q̈_k = −ω_k² q_k (the shapes are mass-orthogonal under the model's own quadrature, so
    M is diagonal and K_kk = ω_k² M_kk, 2.47), and the force summation of the blade's inertia
    must equal the modal-stiffness moment
        M_x = −Σ_k ω_k² q_k ∫ m (r − r_root) φ_ky dr,   M_y = Σ_k ω_k² q_k ∫ m (r − r_root) φ_kx dr
    (the mode-displacement moment), to round-off: nothing else loads the blade."""
    t = _geometry(turbine, math.radians(5.0), math.radians(2.5))
    kin, (phi_x, phi_y), omega = _test_flexible(t, 0.0, active=tuple(range(9)))
    span, m, _, _ = _st(t)
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.normal(scale=[1.0, 0.5, 0.2], size=(3, 3)).ravel(), np.zeros(5)])
    qd = np.concatenate([rng.normal(size=9), np.zeros(5)])
    psi = 0.7
    f4 = jnp.zeros((3, t.planform.span.shape[0], 3))
    qdd = kin.accelerations(jnp.asarray(q), jnp.asarray(qd), jnp.zeros(()), jnp.zeros(()), jnp.asarray(psi), f4)
    np.testing.assert_allclose(np.asarray(qdd[:9]).reshape(3, 3), -(omega**2)[None, :] * q[:9].reshape(3, 3),
                               rtol=1e-9)
    mom = _inertial(_model(t, kin), _state(psi, q, qd), 0.0, 0.0, qdd)
    sx = np.trapezoid(m * span * phi_x, span, axis=-1)  # ∫ m (r − r_root) φ_kx dr, (mode,)
    sy = np.trapezoid(m * span * phi_y, span, axis=-1)
    qb = q[:9].reshape(3, 3)
    ref_x = -np.sum(omega**2 * qb * sy, axis=1)
    ref_y = np.sum(omega**2 * qb * sx, axis=1)
    scale = np.max(np.abs(np.concatenate([ref_x, ref_y])))
    np.testing.assert_allclose(mom[:, 0], ref_x, rtol=1e-9, atol=1e-10 * scale)
    np.testing.assert_allclose(mom[:, 1], ref_y, rtol=1e-9, atol=1e-10 * scale)


def _station_sum(model, shapes, state, omega, omega_dot, qdd):
    """The force summation written out station by station (the reference implementation): a
    SectionModes at the st stations with the shapes ``(phi_x, phi_y)`` there, the generated
    ``section_positions_and_velocities``, its velocity turned to frame 0 and differentiated in
    time by jax.jvp along (q̇, q̈, Ω, Ω̇); (blade, 2) moments of gravity and inertia."""
    kin, t = model.kinematics, model.turbine
    p = kin.params
    span_np, m, y0, hub = _st(t)
    span = jnp.asarray(span_np)
    pf = t.planform
    stations = SectionModes.from_shapes(hub + span, hub + span, shapes[0], shapes[1],
                                        jnp.interp(span, pf.span, pf.sweep), jnp.asarray(y0))

    def velocity0(q, qd, psi, om):
        r0, v4 = gen.section_positions_and_velocities(q, qd, om, psi, p, stations)
        a01, a12, a23, a34 = gen.frame_tensors(q, psi, p)
        a04 = jnp.einsum("ij,bjk,kl,lm->bim", a34, a23, a12, a01)
        return jnp.einsum("bji,bsj->bsi", a04, v4), (a04, r0)

    (v0, (a04, _)), (acc0, _) = jax.jvp(velocity0, (state.q, state.qd, state.azimuth, omega),
                                        (state.qd, qdd, omega, omega_dot))
    # the generated velocity is the time derivative of the generated position
    _, dr0 = jax.jvp(lambda q, psi: velocity0(q, state.qd, psi, omega)[1][1], (state.q, state.azimuth),
                     (state.qd, omega))
    np.testing.assert_allclose(np.asarray(dr0), np.asarray(v0), rtol=1e-10, atol=1e-10)
    acc4 = jnp.einsum("bij,bsj->bsi", a04, acc0)
    g4 = jnp.einsum("bij,j->bi", a04, jnp.stack([jnp.zeros(()), jnp.zeros(()), p.gravity]))
    qb = state.q[:9].reshape(3, 3)
    r4 = jnp.stack([stations.x0[None] + qb @ stations.phi_x, stations.y0[None] + qb @ stations.phi_y,
                    jnp.broadcast_to(span, (3, span.shape[0]))], -1)  # from the root (0, 0, R_h)
    wm = 0.5 * (np.concatenate([[0.0], np.diff(span_np)]) + np.concatenate([np.diff(span_np), [0.0]])) * m
    mom = jnp.einsum("s,bsi->bi", jnp.asarray(wm), jnp.cross(r4, g4[:, None, :] - acc4))
    return np.asarray(mom[:, :2])


def test_flexible_force_summation_equals_station_by_station_generated_kinematics(turbine):
    """Rotating, gravity on, tower DOFs and shaft torsion moving, Ω̇ ≠ 0, arbitrary q, q̇, q̈: the
    factored sum (frame motion × basis mass integrals) equals the station-by-station force
    summation with the generated velocity differentiated by jax.jvp, to round-off."""
    t = _geometry(turbine, math.radians(5.0), math.radians(2.5))
    kin, shapes, _ = _test_flexible(t, G)
    model = _model(t, kin)
    rng = np.random.default_rng(11)
    q = rng.normal(scale=0.3, size=14)
    q[9:] *= [0.3, 0.3, 0.003, 0.003, 0.003]
    qd, qdd = rng.normal(scale=0.5, size=14), rng.normal(scale=0.5, size=14)
    state = _state(0.4, q, qd)
    omega, omega_dot = jnp.asarray(0.673), jnp.asarray(0.02)
    mom = _inertial(model, state, omega, omega_dot, qdd)
    ref = _station_sum(model, shapes, state, omega, omega_dot, jnp.asarray(qdd))
    np.testing.assert_allclose(mom, ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))


def test_root_moment_gradients_match_central_differences(turbine):
    """Reverse-mode gradients of the flexible root moments with respect to Ω, Ω̇, the state and
    the blade mass scale are finite and equal central differences (standstill too: no
    singular expression)."""
    t = _geometry(turbine, math.radians(5.0), math.radians(2.5))
    kin, _, _ = _test_flexible(t, G)
    rng = np.random.default_rng(3)
    q0, qd0, qdd0 = (jnp.asarray(rng.normal(scale=0.2, size=14) * np.r_[np.ones(9), 1e-2 * np.ones(5)])
                     for _ in range(3))

    def f(x):  # x = (Ω, Ω̇, mass scale, shift of q along q̇)
        k = eqx.tree_at(lambda k: k.integrals.mass, kin, kin.integrals.mass * x[2])
        zero = {"root_mx_aero": jnp.zeros((3,)), "root_my_aero": jnp.zeros((3,))}
        out = sm.blade_root_moments(_model(t, k), _state(0.4, q0 + x[3] * qd0, qd0), zero, x[0], x[1], qdd0)
        return jnp.sum(out["root_mx"] * jnp.asarray([1.0, 0.5, 0.2])) + 0.3 * jnp.sum(out["root_my"])

    fj, grad = jax.jit(f), jax.jit(jax.grad(f))
    for omega in (0.673, 0.0):
        x = jnp.asarray([omega, 0.02, 1.0, 0.0])
        g = np.asarray(grad(x))
        assert np.all(np.isfinite(g))
        for i, h in enumerate((1e-5, 1e-5, 1e-6, 1e-6)):
            e = np.zeros(4)
            e[i] = h
            fd = (float(fj(x + e)) - float(fj(x - e))) / (2 * h)
            np.testing.assert_allclose(g[i], fd, rtol=1e-6, atol=1e-7 * abs(float(fj(x))))


@pytest.mark.slow
def test_flexible_free_vibration_with_the_simulators_fe_modes(turbine):
    """The free-vibration check with the simulator's own finite-element modes
    (``structural_inputs``). These are orthogonal under the FE model's consistent mass matrix
    (with rotary inertia, torsion, centre-of-mass offsets), not under the generated model's
    ∫ m (φ_ix φ_jx + φ_iy φ_jy) dz over the stations, whose normalised off-diagonal is up to
    ε = 6.7e-3 (1st/2nd flap); the coupling enters q̈ = −M⁻¹ K q, so q̈_k departs from −ω_k² q_k
    at first order in ε, and the force-summation and mode-displacement moments agree to that
    order, not to round-off (measured, one mode excited at a time: 0.35 %, 0.12 %, 1.35 % of the
    largest moment). Tolerance: 3 ε of the largest moment."""
    from harpy_jax.sim.structure import FlexibleKinematics, structural_inputs
    from harpy_jax.structure.modes import blade_modes

    t = _geometry(turbine, math.radians(5.0), math.radians(2.5))
    integrals, sections, _ = structural_inputs(t)
    modes = blade_modes(t, 3)
    phi_x, phi_y = np.asarray(modes.phi_x), np.asarray(modes.phi_y)
    omega = np.asarray(integrals.omega)
    params = StructuralParams.from_turbine(t, gravity=0.0)
    params = eqx.tree_at(lambda p: p.blade_offset, params, jnp.asarray([2 * math.pi * b / 3 for b in range(3)]))
    kin = FlexibleKinematics(params=params, integrals=integrals, sections=sections, damping=jnp.zeros((14,)),
                             active=tuple(range(9)), coefficients=gen.coefficients(params, integrals))
    m = np.asarray(integrals.mass)
    mm = m[4:7, 4:7] + m[7:10, 7:10]
    eps = np.max(np.abs(mm - np.diag(np.diag(mm))) / np.sqrt(np.outer(np.diag(mm), np.diag(mm))))
    assert eps < 1e-2
    span, mass, _, _ = _st(t)
    sx = np.trapezoid(mass * span * phi_x, span, axis=-1)
    sy = np.trapezoid(mass * span * phi_y, span, axis=-1)
    f4 = jnp.zeros((3, t.planform.span.shape[0], 3))
    tol = 3 * eps
    for k in range(3):
        q = np.zeros(14)
        q[k] = 1.0  # blade 1, mode k
        qdd = kin.accelerations(jnp.asarray(q), jnp.zeros((14,)), jnp.zeros(()), jnp.zeros(()), jnp.asarray(0.3), f4)
        mom = _inertial(_model(t, kin), _state(0.3, q, np.zeros(14)), 0.0, 0.0, qdd)[0]
        ref = np.asarray([-omega[k] ** 2 * sy[k], omega[k] ** 2 * sx[k]])
        np.testing.assert_allclose(mom, ref, atol=tol * np.max(np.abs(ref)))
