"""Quasi-static blade torsion (harpy_jax.sim.torsion): the analytic cantilever, the signs of the
pitching moment and of the aerodynamic-centre offset, the bent-blade coupling (zero for a straight
tilted blade, a brute-force double sum for a curved one), the time step's wiring (torsion with an
infinite GJ is bit-identical to no torsion; the equilibrium is settled; the one-step lag's loop
gain), gradients against central finite differences, the case key, and (slow) the rated pitch at
15 m/s against HAWC2S's flexible-vs-rigid difference."""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax import InputError
from harpy_jax.sim import model as sm
from harpy_jax.sim.case import Case, read_case
from harpy_jax.sim.simulate import build, run, with_sections
from harpy_jax.sim.torsion import QuasiStaticTorsion, cumulative_trapezoid_matrices


def _uniform(span, gj, sc_from_ac=(0.0, 0.0), sc_from_ref=(0.0, 0.0), geometric=False):
    span = np.asarray(span, float)
    n = span.size
    to_tip, from_root, ddz = (jnp.asarray(a) for a in cumulative_trapezoid_matrices(span))
    return QuasiStaticTorsion(
        span=jnp.asarray(span), gj=jnp.full((n,), gj), sc_from_ac=jnp.tile(jnp.asarray(sc_from_ac), (n, 1)),
        sc_from_ref=jnp.tile(jnp.asarray(sc_from_ref), (n, 1)), to_tip=to_tip, from_root=from_root, ddz=ddz,
        geometric=geometric)


def test_uniform_cantilever_under_uniform_moment():
    """θ(r) = m (R r − r²/2) / GJ for a uniform cantilever of length R under a uniform distributed
    moment m (clamped at r = 0, free at R); non-uniform stations, two blades."""
    span = 86.0 * (1.0 - np.cos(np.linspace(0.0, np.pi / 2, 23)))
    gj, m, big_r = 4.0e8, 2.5e3, span[-1]
    tors = _uniform(span, gj)
    m_b = jnp.full((2, span.size), m)
    theta = np.asarray(tors.twist_of_torque(tors.torque(m_b, None, None, None)))
    exact = m * (big_r * span - 0.5 * span**2) / gj
    np.testing.assert_allclose(theta, np.broadcast_to(exact, theta.shape), rtol=1e-10, atol=1e-14)


def test_pure_cm_twists_towards_feather_with_the_analytic_magnitude():
    """A nose-down c_m (< 0, the HAWC2 pc files' sign at positive lift) with no force and the shear
    centre at the aerodynamic centre twists towards feather (θ_el > 0, the pitch sign) by
    ∫ m/GJ with m = −c_m ½ρW²c²; a nose-up c_m the other way."""
    span = np.linspace(0.0, 50.0, 21)
    tors = _uniform(span, 3.0e8)
    chord, v_rel, rho, cm = jnp.full((21,), 3.0), jnp.full((1, 21), 60.0), 1.225, -0.1
    f4 = jnp.zeros((1, 21, 3))
    theta = jnp.zeros((1, 21))
    m = tors.moment_per_length(theta, chord, v_rel, jnp.full((1, 21), cm), f4, rho)
    m_exact = -cm * 0.5 * rho * 60.0**2 * 3.0**2
    np.testing.assert_allclose(np.asarray(m), m_exact, rtol=1e-14)
    th = np.asarray(tors.elastic_twist(theta, chord, v_rel, jnp.full((1, 21), cm), f4, None, rho))
    assert np.all(th[0, 1:] > 0.0) and th[0, 0] == 0.0
    np.testing.assert_allclose(th[0, -1], m_exact * 50.0**2 / 2 / 3.0e8, rtol=1e-12)
    th_up = np.asarray(tors.elastic_twist(theta, chord, v_rel, jnp.full((1, 21), -cm), f4, None, rho))
    np.testing.assert_allclose(th_up, -th, rtol=1e-14)


def test_force_ahead_of_the_shear_centre_twists_towards_stall():
    """Thrust-wise force f_y at an aerodynamic centre ahead of the shear centre (SC aft by d,
    chord along x4 at θ = 0) pushes the leading edge downwind: m = −d f_y (towards stall); at
    θ = 90° the chord is along the rotor axis and the same force has no arm; a tangential force
    f_x at θ = 90° (AC upwind of the SC) gives m = −d f_x."""
    span = np.linspace(0.0, 10.0, 5)
    d = 0.3
    tors = _uniform(span, 1.0e8, sc_from_ac=(-d, 0.0))
    zeros = jnp.zeros((1, 5))
    chord, v = jnp.ones((5,)), zeros
    fy = jnp.zeros((1, 5, 3)).at[..., 1].set(1000.0)
    fx = jnp.zeros((1, 5, 3)).at[..., 0].set(1000.0)
    np.testing.assert_allclose(np.asarray(tors.moment_per_length(zeros, chord, v, zeros, fy, 1.2)), -d * 1000.0)
    quarter = jnp.full((1, 5), math.pi / 2)
    np.testing.assert_allclose(np.asarray(tors.moment_per_length(quarter, chord, v, zeros, fy, 1.2)), 0.0,
                               atol=1e-10)
    np.testing.assert_allclose(np.asarray(tors.moment_per_length(quarter, chord, v, zeros, fx, 1.2)), -d * 1000.0)


def _brute_force_bent_torque(span, r4, f4):
    """T_g(r_i) = −t̂_i · ∫_{r_i}^R (p(s) − p(r_i)) × f(s) ds by an explicit double loop (trapezoid
    over the outboard stations), t̂ from numpy.gradient."""
    n = span.size
    tan = np.gradient(r4, span, axis=0)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    out = np.zeros(n)
    for i in range(n):
        g = np.cross(r4 - r4[i], f4)  # (n, 3)
        val = np.zeros(3)
        for k in range(i, n - 1):
            val += 0.5 * (g[k] + g[k + 1]) * (span[k + 1] - span[k])
        out[i] = -tan[i] @ val
    return out


def test_bent_blade_coupling():
    """The outboard forces' torque about the local axis: zero for a straight blade tilted out of
    the rotor plane (coned and swept: the forces' moment arm is along the axis), and for a curved
    (prebent, deflected) blade the brute-force double sum."""
    span = np.linspace(0.0, 80.0, 17)
    rng = np.random.default_rng(0)
    f4 = np.stack([rng.uniform(100, 500, 17), rng.uniform(1000, 3000, 17), np.zeros(17)], -1)
    tors = _uniform(span, 1.0e9, geometric=True)
    zeros = jnp.zeros((1, 17))
    straight = np.stack([0.02 * span, -0.05 * span, span], -1)
    t = tors.torque(zeros, zeros, jnp.asarray(straight)[None], jnp.asarray(f4)[None])
    np.testing.assert_allclose(np.asarray(t), 0.0, atol=1e-9 * np.max(np.abs(f4)) * 80.0**2)
    curved = np.stack([0.001 * span**1.5, -3.0 * (span / 80.0) ** 2 + 6.0 * (span / 80.0) ** 3, span], -1)
    t = np.asarray(tors.torque(zeros, zeros, jnp.asarray(curved)[None], jnp.asarray(f4)[None]))[0]
    ref = _brute_force_bent_torque(span, curved, f4)
    np.testing.assert_allclose(t, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    # a blade bent downwind (y grows outboard) with a driving force f_x twists towards feather
    bent = np.stack([np.zeros(17), 5.0 * (span / 80.0) ** 2, span], -1)
    fx = np.zeros((17, 3))
    fx[:, 0] = 300.0
    t = np.asarray(tors.torque(zeros, zeros, jnp.asarray(bent)[None], jnp.asarray(fx)[None]))[0]
    assert np.all(t[:-1] > 0.0)


_initial = eqx.filter_jit(sm.initial_state)
_run = eqx.filter_jit(run)


@pytest.fixture(scope="module")
def small():
    return with_sections(hj.load_turbine("dtu_10mw"), 8)


def _with_torsion(model, turbine, **kw):
    return eqx.tree_at(lambda m: m.torsion, model, QuasiStaticTorsion.from_turbine(turbine, **kw),
                       is_leaf=lambda x: x is None)


@pytest.fixture(scope="module")
def setup(small):
    """A rigid 8-section DTU 10 MW at 10 m/s (no tilt and cone: axisymmetric; static polars)
    without and with torsion; its equilibria."""
    case = Case(duration=0.2, wind_speed=10.0, rotor_speed=0.95, dynamic_stall=False, tilt=0.0, cone=0.0)
    model, op = build(small, case)
    model = dataclasses.replace(model, unroll_stages=False)  # the stages as a scan: quicker to compile
    tors = _with_torsion(model, small)
    return model, tors, op, _initial(model, op), _initial(tors, op)


def test_infinite_gj_is_bit_identical_to_no_torsion(setup):
    """With GJ = ∞ the elastic twist is exactly 0 and twist + 0 is the planform's twist: every
    channel and state of a short run equals the run without torsion bit for bit (the torsion-off
    path is the code path of before; the torsion wiring adds nothing else)."""
    model, tors, op, s0, _ = setup
    stiff = eqx.tree_at(lambda m: m.torsion.gj, tors, jnp.full_like(tors.torsion.gj, jnp.inf))
    s1 = _initial(stiff, op)
    assert np.all(np.asarray(s1.torsion) == 0.0)
    a, out_a, _ = _run(model, s0, op, 4)
    b, out_b, _ = _run(stiff, s1, op, 4)
    for k in out_a:
        np.testing.assert_array_equal(np.asarray(out_a[k]), np.asarray(out_b[k]), err_msg=k)
    assert set(out_b) - set(out_a) == {"tip_twist"}
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(dataclasses.replace(b, torsion=None)),
                    strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_equilibrium_is_settled_and_the_lag_converges(setup):
    """The initial equilibrium iterates the twist with the induction: G(θ₀) = θ₀ to 1e-8 rad, a
    short run keeps it (the one-step lag changes nothing at a settled point), and the loop gain
    ∂G/∂θ_el (spectral radius) is far below 1, so θ_k+1 = G(θ_k) converges (at 11 m/s and
    the .pwr's 9.6 rpm, flexible 40-section DTU 10 MW: 0.023, experiments/015)."""
    _, model, op, _, s0 = setup

    @jax.jit
    def g(th):
        _, pitch, kin, ev = sm.aero_of(model, eqx.tree_at(lambda s: s.torsion, s0, th), op)
        return sm.elastic_twist(model, kin, ev, pitch, th)

    assert float(jnp.max(s0.torsion)) > 0.2 * math.pi / 180  # a real twist towards feather
    assert float(jnp.max(jnp.abs(g(s0.torsion) - s0.torsion))) < 1e-8
    jac = jax.jit(jax.jacfwd(lambda x: g(x.reshape(s0.torsion.shape)).ravel()))(s0.torsion.ravel())
    assert np.max(np.abs(np.linalg.eigvals(np.asarray(jac)))) < 0.2
    _, out, _ = _run(model, s0, op, 4)
    np.testing.assert_allclose(np.asarray(out["tip_twist"]), np.asarray(s0.torsion[:, -1])[None].repeat(4, 0),
                               rtol=0, atol=1e-6)


def test_twist_gradients_match_central_differences(setup):
    """d θ_el / d(GJ scale, pitch + twist, c_m, force) of the torsion function against central
    differences (the loads of the setup's equilibrium), no NaN."""
    _, model, op, _, s0 = setup
    _, pitch, kin, ev = eqx.filter_jit(sm.aero_of)(model, s0, op)
    tors = model.torsion
    chord = model.turbine.planform.chord
    theta0 = pitch + sm.section_twist(model, s0.torsion)

    def tip(x):
        t = eqx.tree_at(lambda m: m.gj, tors, tors.gj * x[0])
        th = t.elastic_twist(theta0 + x[1], chord, ev.v_rel, ev.cm * x[2], ev.f4 * x[3], kin.r4, 1.225)
        return jnp.sum(th[:, -1])

    tip = jax.jit(tip)
    x0 = jnp.ones((4,)).at[1].set(0.0)
    g = np.asarray(jax.jit(jax.grad(tip))(x0))
    assert np.all(np.isfinite(g)) and np.all(g != 0.0)
    for i in range(4):
        e = jnp.zeros((4,)).at[i].set(1e-6)
        fd = (float(tip(x0 + e)) - float(tip(x0 - e))) / 2e-6
        np.testing.assert_allclose(g[i], fd, rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("induction", ["thesis", "hawc2"])
def test_gradients_match_central_differences(small, induction):
    """d(mean power over 0.2 s)/d(pitch) and /d(GJ scale) of a run with torsion (its equilibrium
    included) equal central finite differences, no NaN. With HAWC2's relation this failed while
    the tip section (F = 0) carried load: its start equilibrium then ended in a 2-cycle and the
    power jumped between pitches 1e-5 apart (jax.grad −18.4, the difference −6.1)."""
    case = Case(duration=0.2, wind_speed=9.0, rotor_speed=0.9, pitch=0.02, induction=induction)
    model0, op = build(small, case)
    model = _with_torsion(model0, small)

    def power(pitch, gj_scale):
        m = eqx.tree_at(lambda x: x.torsion.gj, model, model.torsion.gj * gj_scale)
        o = eqx.tree_at(lambda x: x.pitch, op, sm.Schedule.constant(pitch))
        s0 = sm.initial_state(m, o)
        return jnp.mean(run(m, s0, o, 10)[1]["aero_power"]) / 1e6

    f = jax.jit(power)
    g = jax.jit(jax.grad(power, argnums=(0, 1)))(0.02, 1.0)
    assert all(np.isfinite(float(x)) for x in g)
    for i, (h, x0) in enumerate(((1e-5, (0.02, 1.0)), (1e-4, (0.02, 1.0)))):
        xp, xm = list(x0), list(x0)
        xp[i] += h
        xm[i] -= h
        fd = (f(*xp) - f(*xm)) / (2 * h)
        np.testing.assert_allclose(float(g[i]), float(fd), rtol=1e-5)
    assert abs(float(g[1])) > 1e-4  # the stiffness does matter


def test_case_key(tmp_path):
    """``[structure] torsion`` in a case file; a non-boolean is an error naming the key."""
    p = tmp_path / "c.toml"
    p.write_text("[structure]\nflexible = true\ntorsion = true\n")
    assert read_case(p).torsion is True
    p.write_text("[structure]\ntorsion = 1\n")
    with pytest.raises(InputError, match="structure.torsion"):
        read_case(p)


def test_missing_state_is_a_clear_error(setup):
    _, model, op, s0, _ = setup  # the state of the model without torsion
    with pytest.raises(ValueError, match="SimState.torsion"):
        sm.aero_of(model, s0, op)


@pytest.mark.slow
def test_rated_pitch_at_15_m_s_drops_like_hawc2s():
    """With torsion the pitch for rated power at 15 m/s (the controller's operating point, rigid
    prebent blade at ψ = 0) drops by 0.65° (measured, experiments/015); HAWC2S's flexible minus
    rigid optimum is 10.282308° − 10.819196° = −0.537° (lac_course_hawc2s/data/dtu_10mw_flex.opt
    and dtu_10mw_rigid.opt, 15 m/s). Within 0.15° of it (HAWC2S's difference also has the flap
    deflection, which this undeformed-blade operating point lacks)."""
    from harpy_jax.control import FreeRotor, VariableSpeedPitchController

    tb = hj.load_turbine("dtu_10mw")
    model, op = build(tb, Case(duration=1.0, wind_speed=15.0))
    ctrl = VariableSpeedPitchController.from_turbine(tb, tsr_opt=8.5, cp_opt=0.47)
    op = eqx.tree_at(lambda o: o.control, op, FreeRotor.from_turbine(tb, ctrl), is_leaf=lambda x: x is None)
    f = jax.jit(lambda m: sm.operating_point(m, op, differentiable=False)[1])
    change = math.degrees(float(f(_with_torsion(model, tb))) - float(f(model)))
    assert change == pytest.approx(10.282308 - 10.819196, abs=0.15)


@pytest.fixture(scope="module")
def steady_pair(setup):
    """The steady BEM on the setup's turbine (8 sections, no tilt or cone) at its point, without
    and with torsion."""
    from harpy_jax.aero.steady import steady_state

    model, tors, op, _, _ = setup
    tb, om, v = model.turbine, float(op.rotor_speed.value[0]), float(op.wind.speed)
    return (tb, tors.torsion, om, v, steady_state(tb, v, om, 0.0),
            steady_state(tb, v, om, 0.0, torsion=tors.torsion))


def test_steady_solver_torsion_matches_the_simulator_equilibrium(setup, steady_pair):
    """The steady BEM with torsion (outer fixed point around the implicitly differentiated solve)
    and the time simulator's equilibrium (rigid, axial wind, static polars) with torsion are
    different BEM implementations sharing the torsion model: the same elastic twist (to 1 % of
    the tip value) and the same relative thrust change (to 0.2 % of the thrust). (With the
    40-section blade, 9 m/s, 8.19 rpm, cone 2.5°: tip twist 0.960° steady vs 0.959°, thrust
    −3.41 % vs −3.39 %.)"""
    model, tors, op, s0, s1 = setup
    _, _, _, _, r0, r1 = steady_pair
    assert r0.elastic_twist is None
    t0 = float(_run(model, s0, op, 4)[1]["thrust"][0])
    t1 = float(_run(tors, s1, op, 4)[1]["thrust"][0])
    tw_sim = np.asarray(s1.torsion[0])
    np.testing.assert_allclose(np.asarray(r1.elastic_twist), tw_sim, atol=0.01 * tw_sim[-1])
    d_steady = float(r1.thrust_N / r0.thrust_N) - 1.0
    assert d_steady < -0.01 and abs(d_steady - (t1 / t0 - 1.0)) < 2e-3


@pytest.mark.slow
def test_steady_solver_torsion_gradient(steady_pair):
    """d C_P / d pitch of the steady BEM with torsion equals central differences."""
    from harpy_jax.aero.steady import steady_state

    tb, tors, om, v, _, _ = steady_pair
    f = jax.jit(lambda th: steady_state(tb, v, om, th, torsion=tors).cp)
    g = float(jax.jit(jax.grad(lambda th: steady_state(tb, v, om, th, torsion=tors).cp))(0.02))
    fd = (float(f(0.02 + 1e-6)) - float(f(0.02 - 1e-6))) / 2e-6
    assert np.isfinite(g)
    np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_design_factors_reach_the_torsion(setup, small):
    """The tuning plant's design (harpy_jax.tune.plant): GJ scales with ``stiffness_scale`` and the
    aerodynamic-centre and reference-point offsets follow ``chord_scale``, equal to the torsion
    built from the designed turbine (``QuasiStaticTorsion.from_turbine(design_turbine(...))``), and
    differentiable in the factors."""
    from harpy_jax.tune.plant import Design, Plant, design_turbine, realise

    _, tors, _, _, _ = setup
    design = eqx.tree_at(lambda d: (d.stiffness_scale, d.chord_scale), Design.identity(), (1.3, 1.1))
    plant = eqx.tree_at(lambda p: p.design, Plant.make(tors), design)
    got = realise(plant)[0].torsion
    ref = QuasiStaticTorsion.from_turbine(design_turbine(small, design))
    for name in ("gj", "sc_from_ac", "sc_from_ref"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)), np.asarray(getattr(ref, name)),
                                   rtol=1e-12, atol=1e-12, err_msg=name)

    def tip_offset(s):
        d = eqx.tree_at(lambda d: d.chord_scale, Design.identity(), s)
        return realise(eqx.tree_at(lambda p: p.design, plant, d))[0].torsion.sc_from_ac[-1, 0]

    np.testing.assert_allclose(float(jax.grad(tip_offset)(1.0)), -0.25 * float(small.planform.chord[-1]), rtol=1e-12)
