"""The coupled unsteady-BEM simulator: physics limits, relaxation, yaw, settling, gradients.

Every test runs a DTU 10 MW whose planform is resampled to a few sections and a short time, so
that the whole file stays well under a minute.
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax._errors import InputError
from harpy_jax.aero.inflow import QuasiSteadyInflow
from harpy_jax.aero.stall import SteadyStall
from harpy_jax.aero.unsteady_bem import UnsteadyBEM
from harpy_jax.sim.case import Case, read_case, thesis_case
from harpy_jax.sim.model import Schedule, initial_state, rates
from harpy_jax.sim.simulate import build, run, simulate, with_sections

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def small():
    return with_sections(hj.load_turbine("dtu_10mw"), 9)


def _scan_states(model, state, op, n):
    """n RK4 steps, returning the per-step spanwise quantities the tests need."""
    from harpy_jax.sim.model import aero_of, step

    def body(s, _):
        _, _, kin, ev = aero_of(model, s, op)
        s_new, (out, _) = step(model, s, op)
        w = model.bem.inflow.induced(s.inflow, azimuth=kin.azimuth_b)
        return s_new, {"w_qs_y": ev.w_qs3[..., 1], "w_y": w[..., 1], "a": ev.a, "r": kin.r_plane,
                       "thrust": out["thrust"]}

    return jax.lax.scan(body, state, None, length=n)


def test_actuator_disc_limit(small):
    """No drag, no tip loss, no Glauert: every annulus obeys momentum theory, dC_T = 4a(1 − a)
    (thesis 3.23), and the power follows from it through the rotating-wake energy balance,
    dC_P = dC_T (1 − a)/(1 + a') — which → 4a(1 − a)² (3.24) as a' → 0 — below Betz's 16/27."""
    case = Case(duration=1.0, tilt=0.0, cone=0.0, tip_loss=False, glauert=False, skew=False,
                dynamic_inflow=False, dynamic_stall=False)
    bem = UnsteadyBEM(inflow=QuasiSteadyInflow(), stall=SteadyStall(), tip_loss=False, glauert=False,
                      skew=False, drag=False)
    model, op = build(small, case, bem=bem)
    s0 = initial_state(model, op)
    _, out, _ = run(model, s0, op, 25)
    d_state, _, span = rates(model, s0, op)
    # The initial state is the quasi-steady equilibrium: the induced velocity does not move.
    assert float(jnp.max(jnp.abs(d_state.inflow))) < 1e-6
    r = np.asarray(small.rotor.hub_radius + small.planform.span)
    a = np.asarray(span["a"])[0]
    ap = np.asarray(span["a_prime"])[0]
    fy = np.asarray(span["f_y"])[0]
    v, rho, n_b = 8.0, 1.225, 3
    dct = n_b * fy / (0.5 * rho * v**2 * 2 * np.pi * r)
    inner = slice(1, -1)
    np.testing.assert_allclose(dct[inner], 4 * a[inner] * (1 - a[inner]), rtol=1e-6)
    dcp_local = n_b * np.asarray(span["f_x"])[0] * 0.673 * r / (0.5 * rho * v**3 * 2 * np.pi * r)
    np.testing.assert_allclose(dcp_local[inner], dct[inner] * (1 - a[inner]) / (1 + ap[inner]), rtol=1e-6)
    cp = np.asarray(out["cp"])
    assert 0.4 < cp[-1] < 16 / 27
    assert np.ptp(cp) < 1e-6 * cp[-1]  # steady, rigid, uniform: constant power


def _straight(turbine):
    """The turbine without prebend: the sections' frame 4 y is the rotor axis (cone and tilt 0)."""
    return eqx.tree_at(lambda t: t.planform.prebend, turbine, jnp.zeros_like(turbine.planform.prebend))


@functools.lru_cache(maxsize=None)
def _one_revolution(induction, tau=0.02):
    """A function (model, op) -> per-step records over one revolution of the quasi-steady, drag-
    and tip-loss-free rotor (jit-compiled once per induction model: the wind's yaw is traced)."""
    from harpy_jax.sim.model import aero_of, step

    @eqx.filter_jit
    def rev(model, op):
        s0 = initial_state(model, op)

        def body(s, _):
            _, _, kin, ev = aero_of(model, s, op)
            s_new, (out, _) = step(model, s, op)
            return s_new, {"a": ev.a, "ap": ev.a_prime, "f4": ev.f4, "r": kin.r_plane, "cp": out["cp"],
                           "w_qs3": ev.w_qs3, "u4": jnp.einsum("bij,bsj->bsi", kin.a04, op.wind.velocity(kin.x0, s.t)),
                           "n4": kin.a34[:, :, 1], "w3": ev.w3}

        return jax.lax.scan(body, s0, None, length=int(round(2 * math.pi / 0.673 / 0.02)))[1]

    bem = UnsteadyBEM(inflow=QuasiSteadyInflow(tau=tau), stall=SteadyStall(), tip_loss=False, glauert=False,
                      skew=False, drag=False, induction=induction)
    return rev, bem


def test_actuator_disc_limit_hawc2_induction(small):
    """induction = "hawc2", no drag, no tip loss: every annulus obeys HAWC2's relation
    a = p(dC_T) (Madsen et al. 2020, :func:`~harpy_jax.aero.bem_core.hawc2_axial_induction`)
    instead of 3.23, the power the rotating-wake energy balance dC_P = dC_T (1 − a)/(1 + a'),
    and the rotor stays below that relation's own Betz limit, max_C C (1 − p(C)) = 0.607 at
    C ≈ 1 (momentum theory: 16/27 = 0.593); the initial state is the model's equilibrium."""
    from harpy_jax.aero.bem_core import hawc2_axial_induction

    tb = _straight(small)
    case = Case(duration=1.0, tilt=0.0, cone=0.0, tip_loss=False, dynamic_inflow=False, dynamic_stall=False,
                skew=False, induction="hawc2")
    rev, bem = _one_revolution("hawc2")
    model, op = build(tb, case, bem=bem)
    s0 = initial_state(model, op)
    d_state, _, _ = rates(model, s0, op)
    assert float(jnp.max(jnp.abs(d_state.inflow))) < 1e-6
    rec = rev(model, op)
    r, a, ap = np.asarray(rec["r"]), np.asarray(rec["a"]), np.asarray(rec["ap"])
    v, rho, n_b = 8.0, 1.225, 3
    dct = n_b * np.asarray(rec["f4"])[..., 1] / (0.5 * rho * v**2 * 2 * np.pi * r)
    inner = (slice(None), slice(None), slice(1, -1))
    np.testing.assert_allclose(a[inner], np.asarray(hawc2_axial_induction(dct[inner])), rtol=1e-9, atol=1e-12)
    dcp = n_b * np.asarray(rec["f4"])[..., 0] * 0.673 * r / (0.5 * rho * v**3 * 2 * np.pi * r)
    np.testing.assert_allclose(dcp[inner], dct[inner] * (1 - a[inner]) / (1 + ap[inner]), rtol=1e-9)
    cp = np.asarray(rec["cp"])
    c = np.linspace(0.5, 1.5, 10001)
    betz_h2 = float(np.max(c * (1 - np.asarray(hawc2_axial_induction(c)))))
    assert abs(betz_h2 - 0.607) < 1e-3
    assert 0.45 < cp[-1] < betz_h2 and np.ptp(cp) < 1e-6 * cp[-1]


def test_hawc2_induction_in_yaw_against_momentum(small):
    """Yawed inflow (15°, 30°), quasi-steady, no drag, tip loss or skew correction, straight blade:

    * "hawc2": every element at every instant has the axial induced velocity along the rotor
      axis with a = p(dC_T), C_T on the free wind speed |V0| (Madsen et al. 2020: the relation of
      axial flow, whatever the yaw); "thesis": Glauert's yawed momentum 3.80,
      dC_T = 4 a |u0 + w_n| / |V0| (F = 1, f_g = 1; a of the quasi-steady w_qs, u' with the w
      the blade sees);
    * the rotor power against the actuator-disc energy balance, C_P ≈ Σ dC_T (cos θ − a)/(1 + a')
      (thrust times the flow through the disc, less the swirl): what it leaves out is the work of
      the in-plane wind V0 sin θ on the 1P-varying tangential force, second order in sin θ — so
      the gap is small at 15° and grows like sin²θ to 30°;
    * at the same rotor, HAWC2's relation loses more power in yaw than Glauert's momentum: for a
      given thrust 4a(1 − a) < 4a √(1 − a(2 cos θ − a)), so its a is larger and less wind passes.
    """
    from harpy_jax.aero.bem_core import hawc2_axial_induction

    tb = _straight(small)
    v, rho, n_b = 8.0, 1.225, 3
    cps, gaps = {}, {}
    for induction in ("hawc2", "thesis"):
        rev, bem = _one_revolution(induction)
        for yaw in (0.0, 15.0, 30.0) if induction == "hawc2" else (0.0, 15.0):
            case = Case(duration=1.0, tilt=0.0, cone=0.0, wind_yaw=yaw * DEG, tip_loss=False, dynamic_inflow=False,
                        dynamic_stall=False, skew=False, glauert=False, induction=induction)
            model, op = build(tb, case, bem=bem)
            rec = rev(model, op)
            r, a, ap = np.asarray(rec["r"]), np.asarray(rec["a"]), np.asarray(rec["ap"])
            w_qs = np.asarray(rec["w_qs3"])
            dct = n_b * np.asarray(rec["f4"])[..., 1] / (0.5 * rho * v**2 * 2 * np.pi * r)
            inner = (slice(None), slice(None), slice(1, -1))
            a_qs = -w_qs[..., 1] / v
            if induction == "hawc2":
                np.testing.assert_allclose(a_qs[inner], np.asarray(hawc2_axial_induction(dct[inner])),
                                           rtol=1e-9, atol=1e-12)
            else:
                n4 = np.asarray(rec["n4"])[:, :, None, :]
                # u' = u0 + w_n with the induced velocity the blade sees (w_3,y = n·w)
                u_n = np.asarray(rec["u4"]) + np.asarray(rec["w3"])[..., 1:2] * n4
                np.testing.assert_allclose(dct[inner], (4 * a_qs * np.linalg.norm(u_n, axis=-1) / v)[inner],
                                           rtol=1e-9)
            cp = float(np.mean(rec["cp"]))
            big_r = float(tb.rotor.tip_radius)
            dcp_est = np.mean(dct * (math.cos(yaw * DEG) - a) / (1 + ap), axis=(0, 1))
            est = float(np.trapezoid(dcp_est * 2 * np.pi * r[0, 0], r[0, 0])) / (np.pi * big_r**2)
            cps[induction, yaw], gaps[induction, yaw] = cp, est / cp - 1
    for k, g in gaps.items():
        assert abs(g) < (1e-9 if k[1] == 0.0 else 0.008), (k, g)
    assert abs(gaps["hawc2", 15.0]) < 0.003
    ratio = gaps["hawc2", 30.0] / gaps["hawc2", 15.0]
    assert abs(ratio / (math.sin(30 * DEG) ** 2 / math.sin(15 * DEG) ** 2) - 1) < 0.2
    loss_h2 = cps["hawc2", 15.0] / cps["hawc2", 0.0] - 1
    loss_th = cps["thesis", 15.0] / cps["thesis", 0.0] - 1
    assert loss_h2 < loss_th < 0.0


def test_hawc2_initial_state_is_the_steady_hawc2_solution(small):
    """The time simulation with induction = "hawc2" starts from the equilibrium of the steady
    solver with a_ct = "hawc2" (the same polynomial on the same C_T/F): rigid, uniform axial
    wind, cone 0, static polars, straight blade: a at every section and C_P agree to round-off
    (the tip section, F = 0, carries no load in both, so its induction is zero)."""
    from harpy_jax.aero.steady import steady_state

    tb = eqx.tree_at(lambda t: t.rotor.cone, _straight(small), 0.0)
    case = Case(duration=1.0, tilt=0.0, cone=0.0, dynamic_stall=False, induction="hawc2")
    model, op = build(tb, case)
    s0 = initial_state(model, op)
    _, out, span = rates(model, s0, op)
    st = steady_state(tb, 8.0, 0.673, 0.0, a_ct="hawc2")
    np.testing.assert_allclose(np.asarray(span["a"]), np.broadcast_to(np.asarray(st.a), (3, 9)), rtol=1e-9, atol=1e-12)
    assert abs(float(out["cp"]) / float(st.cp) - 1) < 1e-9


def test_pitch_step_relaxes_with_oye_time_constants(small):
    """After a pitch step the induced velocity follows Øye's two filters (3.85–3.88): replaying
    the simulator's own W_qs(t) and a(t) through an independent fine-step integration of
    3.85–3.86 with τ1, τ2 of 3.87–3.88 reproduces its W(t); W moves gradually (τ2 of a few
    seconds), not at once, and settles at the new quasi-steady equilibrium."""
    case = Case(duration=30.0, tilt=0.0, cone=0.0, skew=False, dynamic_stall=False,
                pitch=((0.0, 1.0, 1.02), (0.0, 0.0, 3.0 * DEG)))
    model, op = build(small, case)
    s0 = initial_state(model, op)
    n = 1000
    _, rec = _scan_states(model, s0, op, n)
    dt = case.dt
    t = np.arange(n) * dt
    k_sec = 5  # a mid-span section of blade 1
    wqs = np.asarray(rec["w_qs_y"])[:, 0, k_sec]
    w = np.asarray(rec["w_y"])[:, 0, k_sec]
    a = np.asarray(rec["a"])[:, 0, k_sec]
    r = float(rec["r"][0, 0, k_sec])
    big_r = float(small.rotor.tip_radius)
    # Independent replay: explicit Euler on a 50× finer grid with W_qs, a interpolated.
    sub = 50
    tf = np.arange(n * sub) * (dt / sub)
    wqs_f = np.interp(tf, t, wqs)
    a_f = np.interp(tf, t, a)
    k = 0.6
    w_int, w_r = wqs[0], wqs[0]
    out = np.empty(n)
    prev_wqs = wqs_f[0]
    for i in range(n * sub):
        if i % sub == 0:
            out[i // sub] = w_r
        tau1 = 1.1 / (1 - 1.3 * min(a_f[i], 0.5)) * big_r / 8.0
        tau2 = (0.39 - 0.26 * (r / big_r) ** 2) * tau1
        h = dt / sub
        dwqs = wqs_f[i] - prev_wqs
        prev_wqs = wqs_f[i]
        w_int = w_int + k * dwqs + h * (wqs_f[i] - w_int) / tau1
        w_r = w_r + h * (w_int - w_r) / tau2
    step_i = int(round(1.0 / dt)) + 1
    jump = abs(wqs[-1] - wqs[0])
    assert jump > 0.05  # the step changes the induction noticeably
    np.testing.assert_allclose(w[step_i:], out[step_i:], atol=0.01 * jump)
    # Gradual: 0.2 s after the step W has moved less than a third of the way, and after 29 s,
    # about 2 τ1, it is still approaching the quasi-steady value (but most of the way there).
    assert abs(w[step_i + 10] - w[0]) < 0.33 * jump
    assert 0.02 * jump < abs(w[-1] - wqs[-1]) < 0.35 * jump
    tau1_0 = 1.1 / (1 - 1.3 * a[0]) * big_r / 8.0
    assert 12.0 < tau1_0 < 30.0  # 1.1 R/V0 / (1 − 1.3a) ≈ 21 s at a ≈ 0.33: a slow effect on this rotor


def test_yawed_inflow_gives_restoring_yaw_moment(small):
    """Wind from +15° (and −15°): the aerodynamic yaw moment about the tower top turns the rotor
    axis towards the wind (positive about +z0 for a wind yawed positively about +z0)."""
    m = {}
    for yaw in (15.0, -15.0):
        case = Case(duration=12.0, tilt=0.0, cone=0.0, wind_yaw=yaw * DEG, dynamic_stall=False)
        res = simulate(small, case, progress=False)
        n_rev = int(round(2 * math.pi / 0.673 / case.dt))
        m[yaw] = float(np.mean(res["yaw_moment"][-n_rev:]))
        assert np.all(np.isfinite(res["yaw_moment"]))
        # Skew angle (3.92) against Burton's approximation (3.93), as the thesis suggests: both put
        # the wake further off the axis than the wind (χ > θ_yaw); 3.92 with the full axial
        # induction, tan χ = sin θ / (cos θ − a) at a ≈ 0.3, gives ≈ 21°, Burton's (1 + 0.6a)θ
        # ≈ 17.7° at 15°.
        chi, chi_b = abs(res["skew_angle"][-1]), abs(res["skew_angle_burton"][-1])
        assert abs(yaw * DEG) < chi_b < chi < 1.3 * chi_b
    assert m[15.0] > 0.0 > m[-15.0]
    np.testing.assert_allclose(m[15.0], -m[-15.0], rtol=0.02)  # mirror symmetry without tilt/shear


def test_short_run_starts_settled(small):
    """From the steady initial state a run does not drift: the mean C_P of the last revolution is
    within 0.3 % of that of the first (the thesis's code, from zero induction, still moves by
    0.5 % after 100 s), and nothing is NaN."""
    case = thesis_case("1.4", duration=20.0, flexible=False)
    res = simulate(small, case, progress=False)
    n_rev = int(round(2 * math.pi / 0.673 / case.dt))
    cp = res["cp"]
    assert np.all(np.isfinite(cp)) and np.all(np.isfinite(res["root_mx"]))
    first, last = np.mean(cp[:n_rev]), np.mean(cp[-n_rev:])
    assert abs(last - first) < 3e-3 * last
    assert 0.40 < last < 0.52
    # Channels: shapes and thesis signs (aerodynamic root M_x negative under a downwind thrust,
    # M_y positive for a driving force).
    assert res["root_mx"].shape == (case.n_steps, 3)
    assert np.all(res["root_mx_aero"] < 0) and np.all(res["root_my_aero"] > 0) and np.all(res["thrust"] > 0)
    # The structural root moments are the aerodynamic ones plus gravity and inertia
    # (blade_root_moments, tested against analytic loads in tests/test_root_loads.py) at each
    # step's azimuth; gravity swings the edgewise moment through zero once per revolution.
    from harpy_jax.sim.model import SimState, blade_root_moments

    model, _ = build(small, case)
    zero = {"root_mx_aero": jnp.zeros((3,)), "root_my_aero": jnp.zeros((3,))}

    def inertial(psi):
        s = SimState(t=jnp.zeros(()), azimuth=psi, inflow=None, stall=None, q=jnp.zeros((0,)), qd=jnp.zeros((0,)))
        out = blade_root_moments(model, s, zero, jnp.asarray(0.673), jnp.zeros(()), jnp.zeros((0,)))
        return jnp.stack([out["root_mx"], out["root_my"]], -1)

    mom = np.asarray(jax.vmap(inertial)(jnp.asarray(res["azimuth"])))
    np.testing.assert_allclose(res["root_mx"] - res["root_mx_aero"], mom[..., 0], rtol=1e-9, atol=1.0)
    np.testing.assert_allclose(res["root_my"] - res["root_my_aero"], mom[..., 1], rtol=1e-9, atol=1.0)
    assert np.min(res["root_my"]) < 0 < np.max(res["root_my"])
    ds = res.to_xarray()
    assert ds["cp"].attrs["units"] == "1" and ds["shaft_torque"].attrs["units"] == "N m"


def _mean_power(small, case, n_steps):
    model0, op0 = build(small, case)

    def f(pitch, chord_scale):
        op = eqx.tree_at(lambda o: o.pitch, op0, Schedule.constant(pitch))
        model = eqx.tree_at(lambda m: m.turbine.planform.chord, model0, model0.turbine.planform.chord * chord_scale)
        s0 = initial_state(model, op)
        _, out, _ = run(model, s0, op, n_steps)
        return jnp.mean(out["aero_power"])

    return f


@pytest.mark.slow
def test_gradient_of_mean_power_matches_central_differences(small):
    """d(mean power over 2 s)/d(pitch) and /d(chord scale) by jax.grad against central finite
    differences (float64, 1e-4 relative), through the steady initialisation and the scan with
    dynamic inflow and dynamic stall on."""
    case = thesis_case("1.4", duration=2.0, flexible=False)
    f = jax.jit(_mean_power(small, case, 100))
    p0, c0 = jnp.asarray(1.0 * DEG), jnp.asarray(1.0)
    g = jax.jit(jax.grad(f, argnums=(0, 1)))(p0, c0)
    assert all(np.isfinite(float(x)) for x in g)
    hp, hc = 1e-5, 1e-5
    fd_p = (f(p0 + hp, c0) - f(p0 - hp, c0)) / (2 * hp)
    fd_c = (f(p0, c0 + hc) - f(p0, c0 - hc)) / (2 * hc)
    np.testing.assert_allclose(float(g[0]), float(fd_p), rtol=1e-4)
    np.testing.assert_allclose(float(g[1]), float(fd_c), rtol=1e-4)
    assert float(g[0]) < 0.0 < float(g[1])  # pitching to feather loses power; more chord gains


def test_case_file_reading(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('name = "x"\nduration = 5.0\n[wind]\nspeed = 9.0\nyaw_deg = 10.0\nshear_exponent = 0.2\n'
                 '[operation]\nrotor_speed_rpm = 6.0\npitch_deg = {time = [0.0, 1.0], value = [0.0, 2.0]}\n')
    c = read_case(p)
    assert c.wind_speed == 9.0 and abs(c.wind_yaw - 10 * DEG) < 1e-15 and c.shear_exponent == 0.2
    assert abs(c.rotor_speed - 6.0 * math.pi / 30) < 1e-15
    assert c.pitch == ((0.0, 1.0), (0.0, 2.0 * DEG))
    p.write_text("[wind]\nspeeed = 9.0\n")
    with pytest.raises(InputError, match="speeed"):
        read_case(p)
    p.write_text("duration = -1.0\n")
    with pytest.raises(InputError, match="duration"):
        read_case(p)
    p.write_text('[aero]\ntip_loss = "yes"\n')
    with pytest.raises(InputError, match="tip_loss"):
        read_case(p)
    p.write_text('[aero]\ninduction = "hawc2"\n')
    assert read_case(p).induction == "hawc2" and Case().induction == "thesis"
    p.write_text('[aero]\ninduction = "glauert"\n')
    with pytest.raises(InputError, match="aero.induction"):
        read_case(p)


def test_structural_damping_ratio_of_a_case(tmp_path, monkeypatch):
    """``[structure] damping_ratio`` is read strictly and reaches the flexible model's builder
    (:func:`harpy_jax.sim.structure.flexible_kinematics`, which adds 2 ζ ω_i M_ii); ζ = 0 is the
    thesis's case 2.1 set-up; a negative ratio is refused with the field named."""
    import harpy_jax.sim.structure as st

    p = tmp_path / "c.toml"
    p.write_text("[structure]\nflexible = true\ndamping_ratio = 0.0\n")
    c = read_case(p)
    assert c.damping_ratio == 0.0 and Case().damping_ratio == 0.005
    p.write_text("[structure]\ndamping_ratio = -0.01\n")
    with pytest.raises(InputError, match=r"structure\.damping_ratio"):
        read_case(p)

    class Built(Exception):
        pass

    def builder(turbine, dt, *, damping_ratio, **kw):
        raise Built(damping_ratio)

    monkeypatch.setattr(st, "flexible_kinematics", builder)
    turbine = hj.load_turbine("dtu_10mw")
    for z in (0.0, 0.02):
        with pytest.raises(Built) as e:
            build(turbine, thesis_case("2.0", duration=1.0, damping_ratio=z))
        assert e.value.args == (z,)


@pytest.mark.slow
def test_quickstart_notebook_runs(tmp_path, monkeypatch):
    """experiments/000_quickstart.ipynb executes top to bottom (short settings)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    nb = nbformat.read(root / "experiments" / "000_quickstart.ipynb", as_version=4)
    monkeypatch.setenv("HARPY_QUICKSTART_DURATION", "1.0")
    monkeypatch.setenv("HARPY_QUICKSTART_SECTIONS", "7")
    monkeypatch.setenv("HARPY_QUICKSTART_FLEXIBLE", "0")
    monkeypatch.setenv("PYTHONPATH", str(root) + ":" + __import__("os").environ.get("PYTHONPATH", ""))
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "mean power" in outs and "nan" not in outs.lower()


@pytest.mark.slow
def test_flexible_case_runs_settled(small):
    """Case 2.0 with the generated flexible structure: finite, the blades bend downwind, the
    tower top moves downwind by about thrust / k_ty, and C_P stays near the rigid value."""
    res = simulate(small, thesis_case("2.0", duration=6.0), progress=False)
    rig = simulate(small, thesis_case("2.0", duration=6.0, flexible=False), progress=False)
    assert np.all(np.isfinite(res["q"])) and np.all(np.isfinite(res["cp"]))
    assert np.all(res["tip_flap"] > 0.5)
    k_ty = float(small.nacelle.k_ty)
    np.testing.assert_allclose(np.mean(res["tower_top_y"]), np.mean(res["thrust"]) / k_ty, rtol=0.1)
    assert abs(np.mean(res["cp"]) - np.mean(rig["cp"])) < 0.03 * np.mean(rig["cp"])


@pytest.mark.slow
def test_harpy_run_writes_netcdf_and_summary(tmp_path):
    """`harpy run CASE.toml --out DIR` writes result.nc (xarray, h5netcdf) and summary.json."""
    import json

    import xarray as xr

    from harpy_jax.cli import main

    p = tmp_path / "c.toml"
    p.write_text('name = "t"\nduration = 1.0\n[structure]\nflexible = false\n[output]\nspanwise_times = [0.5]\n')
    assert main(["run", str(p), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    ds = xr.open_dataset(tmp_path / "out" / "result.nc", engine="h5netcdf")
    assert ds["cp"].attrs["units"] == "1" and ds.sizes["time"] == 50 and ds.sizes["snapshot"] == 1
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["complete"] and 0.4 < summ["last_revolution_mean"]["cp"] < 0.52


def test_builtin_default_case_of_harpy_run():
    """`harpy run` with no argument: the thesis's case 2.0 (table 51), 100 s, flexible, renamed."""
    from harpy_jax.commands.run import default_case
    from harpy_jax.sim.case import thesis_case

    case = default_case()
    ref = thesis_case("2.0")
    assert case.name == "thesis 2.0 (built-in default)"
    assert case.duration == 100.0
    assert case.flexible and ref.flexible
    assert (case.wind_speed, case.rotor_speed, case.pitch) == (8.0, 0.673, 0.0)


@pytest.mark.slow
def test_gradient_of_mean_power_with_hawc2_induction(small):
    """induction = "hawc2": d(mean power over 2 s)/d(pitch), /d(chord scale) by jax.grad equal
    central differences (1e-4 relative) through the steady start and the scan, yawed (case 1.3,
    rigid, dynamic inflow and stall on), no NaN."""
    case = thesis_case("1.3", duration=2.0, flexible=False, induction="hawc2")
    f = jax.jit(_mean_power(small, case, 100))
    p0, c0 = jnp.asarray(1.0 * DEG), jnp.asarray(1.0)
    g = jax.jit(jax.grad(f, argnums=(0, 1)))(p0, c0)
    assert all(np.isfinite(float(x)) for x in g)
    h = 1e-5
    fd_p = (f(p0 + h, c0) - f(p0 - h, c0)) / (2 * h)
    fd_c = (f(p0, c0 + h) - f(p0, c0 - h)) / (2 * h)
    np.testing.assert_allclose(float(g[0]), float(fd_p), rtol=1e-4)
    np.testing.assert_allclose(float(g[1]), float(fd_c), rtol=1e-4)
