"""The tower shadow (harpy_jax.wind.TowerShadow): the potential flow around a cylinder.

Reference: the classical 2-D potential flow past a cylinder of radius R in a uniform stream U
along x (e.g. Batchelor, An Introduction to Fluid Dynamics, §6.6; HAWC2 tower_shadow_method 1,
OpenFAST AeroDyn TwrPotent = 1):

    u = U [1 − R² (x² − y²)/r⁴],   v = −2 U R² x y / r⁴,   r² = x² + y²,

so u = 0 at the stagnation point (x = −R, y = 0), u = 2U on the sides (x = 0, y = ±R), and the
deficit on the axis upstream is U R²/x².
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax._errors import InputError
from harpy_jax.wind import PowerLawShear, TowerShadow, UniformWind, potential_flow_disturbance

@pytest.fixture(scope="module")
def small():
    from harpy_jax.sim.simulate import with_sections

    return with_sections(hj.load_turbine("dtu_10mw"), 5)


U = 8.0
HEIGHT = jnp.asarray([0.0, 115.63])  # DTU 10 MW tower_shadow_potential_2 (htc wind block)
RADIUS = jnp.asarray([4.15, 2.75])


def _radius_at(h):
    return 4.15 + (2.75 - 4.15) * h / 115.63


def _classical(x, y, r_t):
    """(u, v) of the textbook field, x along the stream, y across."""
    r2 = x * x + y * y
    return U * (1 - r_t**2 * (x * x - y * y) / r2**2), -U * 2 * r_t**2 * x * y / r2**2


def _shadow(yaw=0.0):
    return TowerShadow(wind=UniformWind(speed=jnp.asarray(U), yaw=jnp.asarray(yaw)), height=HEIGHT, radius=RADIUS)


def test_field_matches_the_classical_potential_flow():
    """Wind along +y0: the tower frame's x (downstream) is y0, its y is x0."""
    h = 60.0
    r_t = _radius_at(h)
    rs = r_t * (1 + 1e-10)  # on the surface (just outside: r ≤ R is inside, zero disturbance)
    pts = np.array([[0.0, -rs], [rs, 0.0], [-rs, 0.0], [3.0, -7.0], [-2.0, 9.0], [12.0, 1.5], [-5.0, -5.0]])
    x0 = jnp.asarray(np.column_stack([pts[:, 0], pts[:, 1], np.full(len(pts), -h)]))
    v = np.asarray(_shadow().velocity(x0, jnp.zeros(())))
    u_ref, v_ref = _classical(pts[:, 1], pts[:, 0], r_t)
    np.testing.assert_allclose(v[:, 1], u_ref, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(v[:, 0], v_ref, rtol=1e-12, atol=1e-11)
    np.testing.assert_array_equal(v[:, 2], 0.0)
    # stagnation point upstream, twice the speed on both sides
    np.testing.assert_allclose(v[0], [0.0, 0.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(v[1, 1], 2 * U, rtol=1e-9)
    np.testing.assert_allclose(v[2, 1], 2 * U, rtol=1e-9)


def test_symmetries_and_yaw_invariance():
    """u even and v odd across the wind; the field fore-aft symmetric; a yawed wind gives the
    same field turned with it."""
    w = _shadow()
    rng = np.random.default_rng(3)
    p = rng.uniform(-20, 20, (16, 2))
    p = p[np.hypot(p[:, 0], p[:, 1]) > 5.0]
    x0 = lambda a, b: jnp.asarray(np.column_stack([a, b, np.full(len(a), -80.0)]))  # noqa: E731
    t = jnp.zeros(())
    v = np.asarray(w.velocity(x0(p[:, 0], p[:, 1]), t))
    vm = np.asarray(w.velocity(x0(-p[:, 0], p[:, 1]), t))  # mirrored across the wind
    vf = np.asarray(w.velocity(x0(p[:, 0], -p[:, 1]), t))  # mirrored fore-aft
    np.testing.assert_allclose(vm[:, 1], v[:, 1], rtol=1e-13)
    np.testing.assert_allclose(vm[:, 0], -v[:, 0], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(vf[:, 1], v[:, 1], rtol=1e-13)
    np.testing.assert_allclose(vf[:, 0], -v[:, 0], rtol=1e-13, atol=1e-13)
    # yaw: the wind turned by ψ about z0 (UniformWind's direction (−sin ψ, cos ψ)), the points too
    psi = 0.4
    rot = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    q = p @ rot.T
    vy = np.asarray(_shadow(psi).velocity(x0(q[:, 0], q[:, 1]), t))
    np.testing.assert_allclose(vy[:, :2], v[:, :2] @ rot.T, rtol=1e-12, atol=1e-12)


def test_decays_as_r_squared_over_x_squared_upstream():
    h = 30.0
    r_t = _radius_at(h)
    d = np.array([2.0, 5.0, 20.0, 100.0, 1000.0]) * r_t
    x0 = jnp.asarray(np.column_stack([np.zeros_like(d), -d, np.full_like(d, -h)]))
    u0 = jnp.broadcast_to(jnp.asarray([0.0, U, 0.0]), x0.shape)
    dv = np.asarray(potential_flow_disturbance(x0, u0, HEIGHT, RADIUS))
    np.testing.assert_allclose(-dv[:, 1] / U * d**2 / r_t**2, 1.0, rtol=1e-12)
    np.testing.assert_array_equal(dv[:, 0], 0.0)
    assert -dv[-1, 1] / U < 1.000001e-6  # no effect far upstream: 1 ppm at 1000 radii


def test_end_taper_above_the_tower_top():
    """Above the table's last height the disturbance fades as cos²(π/2 · d/R_top), zero beyond
    one top radius (AeroDyn's tower-end taper)."""
    r_top, h_top = 2.75, 115.63
    pt = lambda dh: jnp.asarray([[0.0, -8.0, -(h_top + dh)]])  # noqa: E731
    u0 = jnp.asarray([[0.0, U, 0.0]])
    full = potential_flow_disturbance(pt(0.0), u0, HEIGHT, RADIUS)[0, 1]
    np.testing.assert_allclose(full, -U * r_top**2 / 64.0, rtol=1e-12)
    half = potential_flow_disturbance(pt(0.5 * r_top), u0, HEIGHT, RADIUS)[0, 1]
    np.testing.assert_allclose(half, 0.5 * full, rtol=1e-12)
    assert float(potential_flow_disturbance(pt(1.01 * r_top), u0, HEIGHT, RADIUS)[0, 1]) == 0.0


def test_zero_radius_is_bit_identical_and_none_is_the_same_wind(small, tmp_path):
    inner = PowerLawShear(speed=jnp.asarray(8.0), ref_height=jnp.asarray(119.0), exponent=jnp.asarray(0.2))
    zero = TowerShadow(wind=inner, height=HEIGHT, radius=jnp.zeros(2))
    x0 = jnp.asarray(np.random.default_rng(0).uniform([-60, -20, -200], [60, 20, -30], (50, 3)))
    x0 = x0.at[0].set(jnp.asarray([0.0, 0.0, -50.0]))  # on the tower axis
    np.testing.assert_array_equal(np.asarray(zero.velocity(x0, 0.0)), np.asarray(inner.velocity(x0, 0.0)))
    # the case key: "none" leaves the wind object as it was, "potential" wraps it
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.simulate import build, with_tower_shadow

    tb = small
    case = thesis_case("1.4", duration=1.0, flexible=False)
    _, op = build(tb, case)
    _, op_s = build(tb, case.replace(tower_shadow="potential"))
    assert isinstance(op.wind, PowerLawShear) and with_tower_shadow(op.wind, tb, "none") is op.wind
    assert isinstance(op_s.wind, TowerShadow) and isinstance(op_s.wind.wind, PowerLawShear)
    np.testing.assert_array_equal(np.asarray(op_s.wind.radius), [4.15, 2.75])
    with pytest.raises(InputError, match="tables.tower"):
        with_tower_shadow(op.wind, dataclasses.replace(tb, tower=None), "potential")
    case_file = tmp_path / "c.toml"
    case_file.write_text('[wind]\nkind = "shear"\nspeed = 8.0\ntower_shadow = "potential"\n')
    assert hj.read_case(case_file).tower_shadow == "potential"
    case_file.write_text('[wind]\ntower_shadow = "jet"\n')
    with pytest.raises(InputError, match="wind.tower_shadow"):
        hj.read_case(case_file)


def test_no_nan_at_the_axis_and_gradients_match_finite_differences():
    w = _shadow()
    t = jnp.zeros(())
    axis = jnp.asarray([0.0, 0.0, -50.0])
    vel = jax.jit(lambda x: w.velocity(x, t))
    grad = jax.jit(jax.grad(lambda x: jnp.sum(w.velocity(x, t) ** 2)))
    for p in (axis, jnp.asarray([0.0, -_radius_at(50.0), -50.0]), jnp.asarray([0.0, -0.5, -50.0])):
        assert np.all(np.isfinite(np.asarray(vel(p))))
        assert np.all(np.isfinite(np.asarray(grad(p))))
    g_r = jax.grad(lambda r: jnp.sum(TowerShadow(w.wind, HEIGHT, r).velocity(axis, t)))(RADIUS)
    assert np.all(np.isfinite(np.asarray(g_r)))
    # away from the singular point: autodiff against central differences, in x0 and in the radii
    p = jnp.asarray([2.0, -9.0, -70.0])
    g = np.asarray(jax.jacfwd(vel)(p))
    eps = 1e-6
    fd = np.stack([(np.asarray(vel(p + eps * e)) - np.asarray(vel(p - eps * e))) / (2 * eps)
                   for e in jnp.eye(3)], -1)
    np.testing.assert_allclose(g, fd, rtol=1e-7, atol=1e-9)
    vr = jax.jit(lambda r: TowerShadow(w.wind, HEIGHT, r).velocity(p, t))
    gr = np.asarray(jax.jacfwd(vr)(RADIUS))
    fdr = np.stack([(np.asarray(vr(RADIUS + eps * e)) - np.asarray(vr(RADIUS - eps * e))) / (2 * eps)
                    for e in jnp.eye(2)], -1)
    np.testing.assert_allclose(gr, fdr, rtol=1e-7, atol=1e-9)


def test_converter_reads_the_htc_radius_table(shared, tmp_path):
    """tower_shadow_potential_2 of the v9 step-wind htc gives the committed tower table; without
    it, half the tower's aerodrag diameters (8.3 m, 5.5 m: the same radii)."""
    from harpy_jax.io import hawc2
    from harpy_jax.io.convert import tower_radius_table

    htc_path = shared / "DTU_10MW_RWT" / "hawc2_model" / "htc" / "DTU_10MW_RWT_v9_stepwind.htc"
    htc = hawc2.read_htc(htc_path)
    table, what = tower_radius_table(htc, htc_path)
    assert "tower_shadow_potential_2" in what
    np.testing.assert_array_equal(table["height"], [0.0, 115.63])
    np.testing.assert_array_equal(table["radius"], [4.15, 2.75])
    wind = htc.block("wind")
    wind.blocks = [b for b in wind.blocks if b.name != "tower_shadow_potential_2"]
    table2, what2 = tower_radius_table(htc, htc_path)
    assert "aerodrag" in what2
    np.testing.assert_array_equal(table2["radius"], [4.15, 2.75])
    tb = hj.load_turbine("dtu_10mw")
    np.testing.assert_array_equal(np.asarray(tb.tower.height), [0.0, 115.63])


def test_rigid_run_shows_the_1p_dip_at_the_tower_passage(small):
    """A short rigid run (5 sections, thesis case 1.0: no tilt or cone, 8 m/s uniform) with
    and without the shadow in one vmapped program (the radius table scaled by 1 and 0): blade 1's
    flapwise aerodynamic root moment drops (less negative) in front of the tower (azimuth 0,
    pointing down), most within a few degrees of it, and rises beside it where the potential
    flow speeds up (|lateral offset| > distance upstream), as the field does; nothing moves
    with the blade above the tower top (azimuth π)."""
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.model import initial_state
    from harpy_jax.sim.simulate import build, run

    case = thesis_case("1.0", duration=10.0, flexible=False, tower_shadow="potential")
    model, op = build(small, case)
    model = dataclasses.replace(model, unroll_stages=False)  # the RK4 stages as a scan: compiles faster
    n = int(round(2 * math.pi / 0.673 / case.dt)) + 10  # one revolution

    def one(scale):
        o = eqx.tree_at(lambda x: x.wind.radius, op, op.wind.radius * scale)
        _, out, _ = run(model, initial_state(model, o), o, n)
        return out["root_mx_aero"][:, 0], out["azimuth"]

    (m, psi) = jax.jit(jax.vmap(one))(jnp.asarray([0.0, 1.0]))
    m, psi = np.asarray(m), np.asarray(psi[0])
    d = m[1] - m[0]
    assert np.all(np.isfinite(m))
    ang = np.degrees(np.angle(np.exp(1j * psi)))  # (−180, 180], 0 pointing down
    i = np.argmax(d)
    assert abs(ang[i]) < 3.0  # the dip is centred on the tower
    assert 0.05 < d[i] / abs(m[0].mean()) < 0.4  # a few to tens of per cent at 7–10 m from a 3–4 m tower
    side = (np.abs(ang) > 15) & (np.abs(ang) < 40)
    assert np.all(d[side] < 0)  # faster flow beside the tower: more flapwise load
    # blade 1 above the tower top: no disturbance there, only the memory of the dynamic inflow
    # and stall filters (a few per cent of the dip)
    top = np.abs(np.abs(ang) - 180) < 20
    assert np.max(np.abs(d[top])) < 0.03 * d[i]


def test_harpy_run_has_the_tower_shadow_option():
    import argparse

    from harpy_jax.commands.run import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    assert p.parse_args(["--tower-shadow", "potential"]).tower_shadow == "potential"
    assert p.parse_args([]).tower_shadow is None  # the case file's key stands
    with pytest.raises(SystemExit):
        p.parse_args(["--tower-shadow", "jet"])
