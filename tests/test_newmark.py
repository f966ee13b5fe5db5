"""The implicit Newmark-β step (harpy_jax/sim/newmark.py) against independent references.

(a) linear oscillators: average-acceleration Newmark conserves the energy of an undamped linear
    system exactly, and its period is lengthened by the known ΔT/T = ωh / (2 arctan(ωh/2)) − 1
    ≈ (ωh)²/12 (Hughes, *The Finite Element Method*, §9.3; Géradin & Rixen §7.3);
(b) the generated DTU 10 MW structure at standstill without aerodynamics, every DOF active
    (the tower-top tilt spring 1e17 N m/rad, ω ≈ 3.2e4 rad/s, included): Newmark agrees with RK4
    at a step where RK4 is stable, within the tolerance the schemes' orders give, and stays
    bounded at dt = 0.02 s where RK4 diverges;
(c) the coupled simulator (few sections, a few seconds): Newmark vs RK4 at dt = 0.02 s, rigid and
    flexible, and a gradient against central finite differences.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax._errors import InputError
from harpy_jax.sim.case import read_case
from harpy_jax.sim.newmark import Newmark, solve
from harpy_jax.sim.simulate import build, run, with_sections


def _linear_run(scheme, h, m, k, q0, n_steps):
    """n_steps of M q̈ + K q = 0 with :func:`solve` (no first-order states)."""
    minv_k = jnp.linalg.solve(m, k)
    empty = jnp.zeros((0,))

    def rhs(q, qd, y):
        return -minv_k @ q, empty

    def body(c, _):
        q, qd = c
        q1, qd1, _, _, _ = solve(scheme, h, q, qd, empty, lambda *a: (rhs(*a), None), rhs)
        return (q1, qd1), (q1, qd1)

    _, (qs, qds) = jax.jit(lambda q: jax.lax.scan(body, (q, jnp.zeros_like(q)), None, length=n_steps))(q0)
    return np.concatenate([q0[None], qs]), np.concatenate([np.zeros_like(q0)[None], qds])


def _period(x, h):
    """Mean period from the upward zero crossings (linear interpolation; at a crossing q̈ = 0,
    so the interpolation error is third order: ~1e-7 of a period at ωh = 0.1)."""
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    t = (i + x[i] / (x[i] - x[i + 1])) * h
    return (t[-1] - t[0]) / (len(t) - 1)


@pytest.mark.parametrize("omega_h", [0.1, 0.3, 0.6])
def test_sdof_energy_and_period_elongation(omega_h):
    omega = 2.0
    h = omega_h / omega
    n = int(round(40 * 2 * math.pi / omega / h))  # 40 periods
    m, k = jnp.eye(1), jnp.asarray([[omega**2]])
    q, qd = _linear_run(Newmark(), h, m, k, jnp.ones(1), n)
    energy = 0.5 * qd[:, 0] ** 2 + 0.5 * omega**2 * q[:, 0] ** 2
    np.testing.assert_allclose(energy, energy[0], rtol=1e-12)  # exactly conserved (round-off)
    elong = _period(q[:, 0], h) / (2 * math.pi / omega) - 1.0
    exact = omega_h / (2.0 * math.atan(omega_h / 2.0)) - 1.0  # the scheme's discrete frequency
    np.testing.assert_allclose(elong, exact, rtol=1e-3)  # 1e-3: the crossings' interpolation
    # ≈ (ωh)²/12; the next term is −(ωh)⁴/180, a relative (ωh)²/15.
    np.testing.assert_allclose(elong, omega_h**2 / 12.0, rtol=1.2 * omega_h**2 / 15.0)


def test_two_dof_energy_modal_periods_and_damped_option():
    """Coupled 2-DOF M q̈ + K q = 0: energy ½ q̇ᵀ M q̇ + ½ qᵀ K q conserved, each mode's period
    lengthened by (ω_i h)²/12 (the scheme acts mode by mode on a linear system); γ > ½ damps a
    mode with ωh ≫ 1 that γ = ½ keeps at constant amplitude."""
    m = jnp.diag(jnp.asarray([2.0, 1.0]))
    k = jnp.asarray([[6.0, -2.0], [-2.0, 4.0]])
    w2, vecs = np.linalg.eig(np.linalg.solve(np.asarray(m), np.asarray(k)))
    order = np.argsort(w2)
    w, vecs = np.sqrt(w2[order]), vecs[:, order]
    h = 0.05
    n = int(round(40 * 2 * math.pi / w[0] / h))
    q0 = jnp.asarray(vecs[:, 0] + vecs[:, 1])
    q, qd = _linear_run(Newmark(), h, m, k, q0, n)
    e = 0.5 * np.einsum("ni,ij,nj->n", qd, np.asarray(m), qd) + 0.5 * np.einsum("ni,ij,nj->n", q, np.asarray(k), q)
    np.testing.assert_allclose(e, e[0], rtol=1e-12)
    modal = np.linalg.solve(vecs, q.T)  # (2, n): modal coordinates
    for i in range(2):
        elong = _period(modal[i], h) / (2 * math.pi / w[i]) - 1.0
        np.testing.assert_allclose(elong, (w[i] * h) ** 2 / 12.0, rtol=0.02)
    # ωh = 10: average acceleration keeps the amplitude, γ = 0.6 (β = 0.3025) damps it.
    kk = jnp.asarray([[100.0**2]])
    q_avg, qd_avg = _linear_run(Newmark(), 0.1, jnp.eye(1), kk, jnp.ones(1), 50)
    q_dmp, qd_dmp = _linear_run(Newmark.damped(0.6), 0.1, jnp.eye(1), kk, jnp.ones(1), 50)
    e_avg = 0.5 * qd_avg[:, 0] ** 2 + 0.5 * 1e4 * q_avg[:, 0] ** 2
    e_dmp = 0.5 * qd_dmp[:, 0] ** 2 + 0.5 * 1e4 * q_dmp[:, 0] ** 2
    np.testing.assert_allclose(e_avg, e_avg[0], rtol=1e-12)
    assert e_dmp[-1] < 1e-2 * e_dmp[0]


def test_newmark_options_are_checked():
    with pytest.raises(ValueError, match="gamma"):
        Newmark(gamma=0.4)
    with pytest.raises(ValueError, match="beta"):
        Newmark(beta=0.1, gamma=0.5)
    with pytest.raises(ValueError, match="n_iter"):
        Newmark(n_iter=0)
    assert Newmark.damped(0.6).beta == pytest.approx(0.3025)


# ---------------------------------------------------------------- (b) the turbine's structure


@pytest.fixture(scope="module")
def standstill():
    """The DTU 10 MW structure (modal solver), every DOF active, Ω = 0, no aerodynamic forces;
    initial condition: blade-1 flap 1 m, blade-2 edge 0.3 m, tower fore-aft 0.2 m (from rest)."""
    from harpy_jax.sim.structure import flexible_kinematics

    tb = hj.load_turbine("dtu_10mw")
    kin, note = flexible_kinematics(tb, 0.02, omega=0.0, max_omega_dt=math.inf)
    assert len(kin.active) == kin.n_dof and "none" in note
    n_sec = kin.sections.z.shape[-1]
    f4 = jnp.zeros((tb.rotor.n_blades, n_sec, 3))
    zero = jnp.zeros(())

    def accel(q, qd):
        return kin.accelerations(q, qd, zero, zero, zero, f4)

    q0 = jnp.zeros((kin.n_dof,)).at[0].set(1.0).at[4].set(0.3).at[10].set(0.2)
    return accel, q0, kin


N_OUT = 50  # samples per run (one compiled scan per scheme)


def _runner(accel, scheme):
    """``run(q0, h, inner) -> (N_OUT, dof)``: ``N_OUT`` samples, ``inner`` steps of length h
    apart, of "rk4" (classical) or a :class:`Newmark` from rest at q0. Compiled once."""
    empty = jnp.zeros((0,))

    def rhs(q, qd, y):
        return accel(q, qd), empty

    def one(c, h):
        q, v = c
        if scheme == "rk4":
            k1q, k1v = v, accel(q, v)
            k2q, k2v = v + 0.5 * h * k1v, accel(q + 0.5 * h * k1q, v + 0.5 * h * k1v)
            k3q, k3v = v + 0.5 * h * k2v, accel(q + 0.5 * h * k2q, v + 0.5 * h * k2v)
            k4q, k4v = v + h * k3v, accel(q + h * k3q, v + h * k3v)
            return q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        q1, v1, _, _, _ = solve(scheme, h, q, v, empty, lambda *a: (rhs(*a), None), rhs)
        return q1, v1

    @jax.jit
    def run_(q0, h, inner):
        def outer(c, _):
            c = jax.lax.fori_loop(0, inner, lambda _, c: one(c, h), c)
            return c, c[0]

        return jax.lax.scan(outer, (q0, jnp.zeros_like(q0)), None, length=N_OUT)[1]

    return lambda q0, h, inner: np.asarray(run_(q0, jnp.asarray(h), jnp.asarray(inner, jnp.int32)))


def test_structure_standstill_newmark_vs_rk4_and_stiff_dof(standstill):
    accel, q0, kin = standstill
    rk4, newmark = _runner(accel, "rk4"), _runner(accel, Newmark())
    # Frequencies of the linearised structure at q0 (the tilt spring couples up to ≈ 6.4e4 rad/s).
    jac = np.asarray(jax.jacfwd(lambda q: accel(q, jnp.zeros_like(q)))(q0))
    omegas = np.sort(np.sqrt(np.abs(np.linalg.eigvals(jac))))
    assert omegas[-1] > 3e4 and omegas[-2] < 100.0
    w_flex = omegas[-2]  # the highest flexible mode (≈ 19 rad/s)
    # Reference: RK4 with every DOF active at h = 4e-5 s (ω_max h = 2.5 < 2.8: stable; its
    # error on the flexible modes, ~(ω h)⁴ ω t, is negligible), sampled every 0.01 s for 0.5 s.
    ref = rk4(q0, 4e-5, 250)
    assert np.all(np.isfinite(ref))
    flex = np.asarray([i for i in range(kin.n_dof) if i != 11])  # all but the tilt spring θ_tx
    errs = {}
    for h, inner, refs in ((0.01, 1, ref), (0.02, 1, ref[1::2])):
        nm = newmark(q0, h, inner)[: len(refs)]
        errs[h] = np.max(np.abs(nm[:, flex] - refs[:, flex]))
        # Newmark's phase error after time t is ω t (ωh)²/12 for a mode of frequency ω, so
        # |Δq| ≤ ω t (ωh)²/12 · amplitude with the highest flexible ω.
        t_end = len(refs) * h
        assert errs[h] < w_flex * t_end * (w_flex * h) ** 2 / 12.0 * float(jnp.max(jnp.abs(q0))), (h, errs[h])
        # θ_tx stays at the static size of the couplings (F/K ~ 1e-10 rad), as in the reference.
        assert np.max(np.abs(nm[:, 11])) < 1e-8 and np.max(np.abs(ref[:, 11])) < 1e-8
    # Second order: halving h divides the error by 4 (RK4's own error is far below).
    assert 3.8 < errs[0.02] / errs[0.01] < 4.2, errs
    # dt = 0.02 s with the stiff DOF active: RK4 (ω h ≈ 1300) blows up within 1 s, Newmark stays
    # bounded over 5 s.
    rk = rk4(q0, 0.02, 1)
    assert not np.all(np.isfinite(rk)) or np.max(np.abs(rk)) > 1e6
    nm = newmark(q0, 0.02, 5)
    assert np.all(np.isfinite(nm)) and np.max(np.abs(nm[:, flex])) < 1.5 * float(jnp.max(jnp.abs(q0)))
    assert np.max(np.abs(nm[:, 11])) < 1e-8


# ---------------------------------------------------------------- (c) the coupled simulator


def test_case_file_integrator_keys(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('integrator = "newmark"\n[newmark]\ngamma = 0.6\niterations = 3\n[structure]\n'
                 'flexible = true\nlock_stiff_dofs = false\n')
    c = read_case(p)
    assert c.integrator == "newmark" and not c.lock_stiff_dofs
    assert c.scheme().gamma == 0.6 and c.scheme().beta == pytest.approx(0.3025) and c.scheme().n_iter == 3
    for text, field in [('integrator = "euler"\n', "integrator"),
                        ('[newmark]\ngamma = 0.6\n', "integrator"),
                        ('integrator = "newmark"\n[newmark]\ngama = 0.6\n', "newmark.gama"),
                        ('integrator = "newmark"\n[newmark]\ngamma = 0.4\n', "newmark.gamma"),
                        ('integrator = "newmark"\n[newmark]\nbeta = 0.1\n', "newmark.beta"),
                        ('integrator = "newmark"\n[newmark]\niterations = 0\n', "newmark.iterations"),
                        ('[structure]\nlock_stiff_dofs = "no"\n', "structure.lock_stiff_dofs")]:
        p.write_text(text)
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            read_case(p)


def _both(tb, case, **kw):
    """Outputs of ``case`` with RK4 and with Newmark (``kw`` only for the Newmark run), from the
    same initial state where the same DOFs are active (the steady equilibrium does not depend on
    the integrator)."""
    import equinox as eqx

    from harpy_jax.sim.model import initial_state

    outs, s0, s_active = {}, None, ()
    for name, c in (("rk4", case), ("newmark", case.replace(integrator="newmark", **kw))):
        model, op = build(tb, c)
        if s0 is None or len(model.kinematics.active if model.n_dof else ()) != len(s_active):
            # (each set of active DOFs from its own static equilibrium)
            s0 = eqx.filter_jit(initial_state)(model, op)
            s_active = model.kinematics.active if model.n_dof else ()
        outs[name] = jax.tree_util.tree_map(np.asarray, jax.jit(lambda s: run(model, s, op, c.n_steps)[1])(s0))
    return outs


def _check_close(outs, name, bound_factor):
    """Newmark vs RK4 on one channel (blade 1): every sample within ``bound_factor`` × the
    channel's range over the run, and the means within 1e-5 relative."""
    a, b = outs["rk4"][name], outs["newmark"][name]
    a, b = (a[:, 0], b[:, 0]) if a.ndim > 1 else (a, b)
    assert np.all(np.isfinite(b))
    assert np.max(np.abs(a - b)) < bound_factor * np.ptp(a), (name, np.max(np.abs(a - b)), np.ptp(a))
    assert abs(np.mean(a) - np.mean(b)) < 1e-5 * abs(np.mean(a)), name


@pytest.fixture(scope="module")
def small():
    return with_sections(hj.load_turbine("dtu_10mw"), 7)


@pytest.mark.slow  # 15-25 s: moved out of the default run to keep it under 15 min on 2 cores
def test_coupled_rigid_newmark_vs_rk4(small):
    """Rigid rotor, case 1.4's tilt, cone and shear, dynamic inflow and stall, 5 s at dt = 0.02 s.

    Newmark's first-order states (inflow, stall, azimuth) take the trapezoidal rule: second order,
    a relative error (Ωh)²/12 on what moves at the rotor frequency (the shear and tilt's 1P), so
    each sample of power and thrust is within (Ωh)²/12 × the channel's range of RK4's
    (Ωh = 0.0135: 1.5e-5; measured 0.09 W of a 3.46 MW power whose range is 3e4 W: 3e-6)."""
    case = hj.thesis_case("1.4", duration=5.0)
    outs = _both(small, case)
    bound = (case.rotor_speed * case.dt) ** 2 / 12.0
    for name in ("aero_power", "thrust", "root_mx"):
        _check_close(outs, name, bound)


@pytest.mark.slow
def test_coupled_flexible_newmark_vs_rk4_and_stiff_dofs_active(small):
    """Case 2.0 (flexible, 7 sections), 6 s at dt = 0.02 s: Newmark vs RK4 (stiff tilt spring
    locked in both) within (ω h)²/12 × the channel's range, ω = 11.1 rad/s the highest active
    mode (2nd flap), Newmark's relative phase error on it (measured: power 89 W of a 3e4 W range,
    tip flap 3e-4 m of 1.2 m). Then the same with every DOF active in the Newmark run (the tilt
    spring, 1e17 N m/rad, moves): the same loads within the same bound, since the spring is all
    but rigid."""
    case = hj.thesis_case("2.0", duration=6.0)
    bound = (11.15 * case.dt) ** 2 / 12.0
    outs = _both(small, case)
    for name in ("aero_power", "thrust", "tip_flap", "tower_top_y"):
        _check_close(outs, name, bound)
    outs = _both(small, case, lock_stiff_dofs=False)
    for name in ("aero_power", "thrust", "tip_flap", "tower_top_y"):
        _check_close(outs, name, bound)
    assert np.max(np.abs(outs["newmark"]["q"][:, 11])) < 1e-8  # θ_tx: the static F/K


def _mean_power(tb, case):
    import equinox as eqx

    from harpy_jax.sim.model import Schedule, initial_state

    model, op0 = build(tb, case)

    def f(pitch):
        op = eqx.tree_at(lambda o: o.pitch, op0, Schedule.constant(pitch))
        _, out, _ = run(model, initial_state(model, op), op, case.n_steps)
        return jnp.mean(out["aero_power"]) / 1e6

    return f


@pytest.mark.slow
@pytest.mark.parametrize("flexible", [False, True])
def test_newmark_gradient_matches_central_differences(flexible):
    """d(mean power over 2 s)/d(pitch) through the Newmark scan (its fixed modified-Newton
    iterations, the jacfwd Jacobian and its LU solve) against the central difference, h = 1e-5
    (float64). Rigid: case 1.4, 9 sections, pitch 1° (the RK4 gradient test's point); flexible:
    case 2.0, 7 sections, pitch 0.01 rad. (At the rigid rotor's pitch 0.01 rad, 7 sections, the
    central differences themselves move by 1e-4 between h = 1e-5 and 1e-6, for RK4 as for Newmark:
    the polars' piecewise-linear tables; that point is not used.) Slow: the reverse-mode compile
    of the flexible Newmark step takes ~8 min on the shared machine (rigid ~2 min)."""
    tb = with_sections(hj.load_turbine("dtu_10mw"), 7 if flexible else 9)
    case = hj.thesis_case("2.0" if flexible else "1.4", duration=2.0, flexible=flexible, integrator="newmark")
    f = _mean_power(tb, case)
    p0 = jnp.asarray(0.01 if flexible else math.radians(1.0))
    g = float(jax.jit(jax.grad(f))(p0))
    fj = jax.jit(f)
    fd = (float(fj(p0 + 1e-5)) - float(fj(p0 - 1e-5))) / 2e-5
    assert np.isfinite(g) and g < 0.0  # pitching to feather loses power
    assert g == pytest.approx(fd, rel=1e-4)

