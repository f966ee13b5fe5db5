"""Controller family, tuning and drivetrain (harpy_jax.control), checked on a toy analytic rotor.

The plant is :class:`harpy_jax.control.AnalyticRotor`: Heier's analytic C_P(λ, θ) surface on a
rigid rotor sized like the DTU 10 MW (R = 89.17 m, I_R = 1.56e8 kg m², n_g = 50, I_G = 1500.5 kg m²,
η = 0.94, 10 MW at 9.6 rpm). References are analytic: closed-form limits of the formulas,
a scipy optimisation of the numpy C_P formula, the damping ratio estimated from the closed loop's
step response by a least-squares fit of a damped sinusoid (scipy), central finite differences.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import curve_fit, minimize

import harpy_jax.control as hc
from harpy_jax._errors import InputError
from harpy_jax.control import drivetrain as dtm
from harpy_jax.control import tuning
from harpy_jax.control._filters import low_pass_step
from harpy_jax.turbine import Drivetrain

R = 89.17
RATED_POWER = 10e6
RATED_SPEED = 1.005  # rad/s (9.6 rpm)
MIN_SPEED = 0.628  # rad/s (6 rpm)
ETA = 0.94
N_G = 50.0
DT = 0.05
N_STEPS = 1600  # 80 s: every closed-loop run below has this length, so one compilation serves all
WINDS_ABOVE = np.linspace(11.0, 25.0, 15)


def _f(x):
    return jnp.asarray(x, dtype=jnp.float64)


@pytest.fixture(scope="module")
def rotor():
    dt = Drivetrain(gearbox_ratio=_f(N_G), generator_inertia=_f(1500.5), efficiency=_f(ETA))
    return hc.AnalyticRotor(radius=_f(R), rotor_inertia=_f(1.56e8), drivetrain=dt)


def _design(rotor, constant_power=False, zeta=0.7, **kw):
    return hc.VariableSpeedPitchController.from_design(
        rotor.aero_torque,
        rated_power=RATED_POWER, rated_rotor_speed=RATED_SPEED, min_rotor_speed=MIN_SPEED,
        rotor_radius=R, rotor_inertia=rotor.rotor_inertia, drivetrain=rotor.drivetrain,
        winds=WINDS_ABOVE, pitch_frequency=0.06, pitch_damping=zeta, constant_power=constant_power,
        dt=DT, **kw,
    )


@pytest.fixture(scope="module")
def ctrl(rotor):
    return _design(rotor)


_sim = eqx.filter_jit(hc.simulate)


def _steady_pitch(rotor, v):
    q_r = RATED_POWER / (ETA * RATED_SPEED)
    return tuning.steady_pitch(rotor.aero_torque, v, RATED_SPEED, q_r, 0.0, math.radians(30.0))


def _run(rotor, ctrl, wind, omega0, pitch0=0.0):
    wind = jnp.broadcast_to(_f(wind), (N_STEPS,)) if np.ndim(wind) == 0 else _f(wind)
    out = _sim(rotor, ctrl, wind, _f(DT), _f(omega0), _f(pitch0))
    return {k: np.asarray(v) for k, v in out.items()}


TIME = np.arange(N_STEPS) * DT


# ------------------------------------------------------------------------------------ drivetrain
def test_two_mass_drivetrain_sums_to_d16_and_has_the_analytic_torsion_frequency():
    d = Drivetrain(gearbox_ratio=_f(N_G), generator_inertia=_f(1500.5), efficiency=_f(ETA))
    i_r, k, c = 1.56e8, 2.3e9, 0.0
    q, qg = 7.0e6, 1.9e5
    d_r, d_g, _ = dtm.two_mass_rates(q, qg, 1.0, 0.999, 1e-3, i_r, d, k, c)
    # summing the two-mass equations weighted by their inertias gives the rigid balance D.16
    total = i_r * d_r + N_G**2 * 1500.5 * d_g
    np.testing.assert_allclose(total, q - N_G * qg / ETA, rtol=1e-12)
    rigid = dtm.rotor_acceleration(q, qg, i_r, d)
    np.testing.assert_allclose(rigid * (i_r + N_G**2 * 1500.5), q - N_G * qg / ETA, rtol=1e-12)
    # free-free torsion mode: ω² = k (1/I_R + 1/(n_g² I_G)) (two inertias on one spring)
    f = lambda x: jnp.stack(dtm.two_mass_rates(0.0, 0.0, x[0], x[1], x[2], i_r, d, k, c))  # noqa: E731
    jac = jax.jacfwd(f)(jnp.zeros(3))
    w = np.sort(np.abs(np.linalg.eigvals(np.asarray(jac)).imag))[-1]
    np.testing.assert_allclose(w**2, k * (1 / i_r + 1 / (N_G**2 * 1500.5)), rtol=1e-10)


def test_blade_inertia_of_a_uniform_blade_is_the_closed_form():
    span = jnp.linspace(0.0, 86.0, 2001)
    m, h, cone = 400.0, 2.8, math.radians(2.5)
    got = dtm.blade_inertia(span, jnp.full_like(span, m), h, cone)
    exact = m * math.cos(cone) ** 2 * ((h + 86.0) ** 3 - h**3) / 3.0
    np.testing.assert_allclose(got, exact, rtol=1e-6)


def test_rotor_inertia_of_the_dtu_10mw_is_three_blades_plus_hub():
    from harpy_jax import load_turbine

    t = load_turbine("dtu_10mw")
    blade = dtm.blade_inertia(t.structure.span, t.structure.mass, t.rotor.hub_radius, t.rotor.cone)
    i_r = hc.rotor_inertia(t)
    # hub inertia about the shaft axis: WT_general_properties.xlsx 'Overall', 325670.96 kg m²
    np.testing.assert_allclose(i_r - 3 * blade, 325670.9596, rtol=1e-3)
    # independent quadrature of ∫ m r² ds (Simpson's rule on the same st table, numpy)
    s, mass = np.asarray(t.structure.span), np.asarray(t.structure.mass)
    r = (float(t.rotor.hub_radius) + s) * math.cos(float(t.rotor.cone))
    from scipy.integrate import simpson

    np.testing.assert_allclose(blade, simpson(mass * r**2, x=s), rtol=5e-3)


# ------------------------------------------------------------------------------------ tuning
def test_torque_and_pitch_gains_equal_the_thesis_formulas():
    inertia, fn, zeta = 1.6e8, 0.05, 0.7
    wn = 2 * math.pi * fn
    # thesis 3.106-3.107 (n_g = 1 in the thesis's notation)
    kp, ki = tuning.torque_gains(fn, zeta, inertia, ETA, 1.0)
    np.testing.assert_allclose([kp, ki], [2 * ETA * zeta * wn * inertia, ETA * wn**2 * inertia], rtol=1e-12)
    # D.62 and D.65 with the sign of D.61 kept; dQG/dΩ of constant power -P/Ω² (D.59)
    dqdth, p = -4.0e7, 10e6
    load = tuning.generator_load_slope(p, RATED_SPEED, ETA, True)
    kp, ki = tuning.pitch_gains(fn, zeta, inertia, dqdth, load_slope=load)
    np.testing.assert_allclose(ki, wn**2 * inertia / -dqdth, rtol=1e-12)
    np.testing.assert_allclose(kp, (2 * zeta * wn * inertia + p / (ETA * RATED_SPEED**2)) / -dqdth, rtol=1e-12)
    f_back, z_back = tuning.natural_frequency_from_gains(kp, ki, inertia, dqdth, load)
    np.testing.assert_allclose([f_back, z_back], [fn, zeta], rtol=1e-12)


def test_pole_placement_with_lags_puts_the_design_pair_on_the_closed_loop():
    inertia, b, c0, fn, zeta = 1.6e8, -4.0e7, 2.0e6, 0.06, 0.6
    np.testing.assert_allclose(
        tuning.gains_from_poles(fn, zeta, inertia, b, c0), tuning.gains_from_frequency(fn, zeta, inertia, b, c0),
        rtol=1e-12,
    )
    lags = (0.4, 0.2, 0.025)
    kp, ki = tuning.gains_from_poles(fn, zeta, inertia, b, c0, lags)
    poles = np.asarray(tuning.closed_loop_poles(kp, ki, inertia, b, c0, lags))
    wn = 2 * math.pi * fn
    target = wn * (-zeta + 1j * math.sqrt(1 - zeta**2))
    assert np.min(np.abs(poles - target)) < 1e-8 * wn
    assert np.all(poles.real < 0.0)


def _heier_cp_numpy(lam, th_deg):
    inv = 1.0 / (lam + 0.08 * th_deg) - 0.035 / (th_deg**3 + 1.0)
    return 0.5176 * (116.0 * inv - 0.4 * th_deg - 5.0) * np.exp(-21.0 * inv) + 0.0068 * lam


def test_optimal_tip_speed_ratio_and_k_omega_squared(rotor):
    lam, cp = tuning.optimal_tip_speed_ratio(rotor.aero_torque, R, 8.0)
    res = minimize(lambda x: -_heier_cp_numpy(x[0], 0.0), [7.0], method="Nelder-Mead", options=dict(xatol=1e-10, fatol=1e-14))
    np.testing.assert_allclose(lam, res.x[0], rtol=1e-6)
    np.testing.assert_allclose(cp, -res.fun, rtol=1e-10)
    # at λ_opt the generator's load n_g K Ω² / η balances the aerodynamic torque (D.5), any wind
    k = tuning.optimal_mode_gain(cp, lam, R, ETA, N_G)
    for v in (5.0, 9.0):
        om = lam * v / R
        np.testing.assert_allclose(N_G * k * om**2 / ETA, rotor.aero_torque(v, om, 0.0), rtol=1e-9)


def test_fit_gain_schedule_recovers_a_known_quadratic_and_uses_jax_grad():
    # Q(V, Ω, θ) = Q_r (V/12)² − c (θ + θ²/(2 K1) + θ³/(3 K2)) Ω/Ω_r: along Ω = Ω_r, ∂Q/∂θ is
    # exactly -c (1 + θ/K1 + θ²/K2), so the fit (3.117) must return c, 1/K1 and 1/K2.
    q_r, c, k1, k2 = 1.0e7, 3.0e7, 0.3, -0.15

    def torque(v, om, th):
        return q_r * (v / 12.0) ** 2 - c * (th + th**2 / (2 * k1) + th**3 / (3 * k2)) * om / RATED_SPEED

    winds = np.linspace(10.0, 16.0, 9)
    s = tuning.fit_gain_schedule(torque, winds, RATED_SPEED, q_r, 0.0, 0.5)
    np.testing.assert_array_equal(np.asarray(s.above_rated), (winds >= 12.0).astype(float))
    np.testing.assert_allclose([s.dq_dtheta_0, s.inv_k1, s.inv_k2], [-c, 1 / k1, 1 / k2], rtol=1e-8)
    s_hi = tuning.fit_gain_schedule(torque, winds, RATED_SPEED, q_r, 0.0, 0.5, min_fit_pitch=0.05)
    assert 0 < np.sum(np.asarray(s_hi.above_rated)) < np.sum(np.asarray(s.above_rated))
    np.testing.assert_allclose([s_hi.dq_dtheta_0, s_hi.inv_k1, s_hi.inv_k2], [-c, 1 / k1, 1 / k2], rtol=1e-8)
    # the steady pitch gives the target torque, and ∂Q/∂θ there equals central differences
    m = winds >= 12.0
    q = np.array([torque(v, RATED_SPEED, th) for v, th in zip(winds[m], np.asarray(s.pitch)[m])])
    np.testing.assert_allclose(q, q_r, rtol=1e-9)
    h = 1e-6
    for v, th, d in zip(winds[m], np.asarray(s.pitch)[m], np.asarray(s.dq_dtheta)[m]):
        fd = (torque(v, RATED_SPEED, th + h) - torque(v, RATED_SPEED, th - h)) / (2 * h)
        np.testing.assert_allclose(d, fd, rtol=1e-7)


def test_dtu_10mw_defaults_are_the_xlsx_values():
    from harpy_jax import load_turbine

    t = load_turbine("dtu_10mw")
    c = hc.VariableSpeedPitchController.from_turbine(t, tsr_opt=7.5, cp_opt=0.4679327039369)
    # WT_general_properties.xlsx, sheet 'Control': pitch 0-25 deg, 8 deg/s, KI 0.64, KP 1.5, KK 14 deg
    np.testing.assert_allclose(np.degrees([c.min_pitch, c.max_pitch, c.max_pitch_rate]), [0.0, 25.0, 8.0], rtol=1e-12)
    np.testing.assert_allclose([c.pitch_kp, c.pitch_ki], [1.5, 0.64], rtol=1e-12)
    np.testing.assert_allclose(1.0 / c.inv_k1, math.radians(14.0), rtol=1e-12)
    assert float(c.inv_k2) == 0.0
    # sheet 'Overall': 10 MW, 6-9.6 rpm, gearbox 50; K of 3.99 from λ = 7.5 and C_P = 0.4679
    np.testing.assert_allclose([c.rated_power, c.rated_rotor_speed * 30 / math.pi, c.min_rotor_speed * 30 / math.pi],
                               [10e6, 9.6, 6.0], rtol=2e-3)
    r = float(t.rotor.tip_radius)
    k = 0.94 * 1.225 * math.pi * r**5 * 0.4679327039369 / (2 * 50.0 * 7.5**3)
    np.testing.assert_allclose(c.optimal_mode_gain, k, rtol=1e-12)
    # the documented way to derive the gains: from_design with the turbine's data and a torque
    # function (here Heier's surface on the DTU rotor radius: no wake to freeze, wake=None)
    heier = hc.AnalyticRotor(radius=t.rotor.tip_radius, rotor_inertia=hc.rotor_inertia(t), drivetrain=t.drivetrain)
    tuned = hc.VariableSpeedPitchController.tuned_for(t, heier.aero_torque, pitch_frequency=0.06, pitch_damping=0.7,
                                                      wake=None)
    np.testing.assert_allclose([tuned.rated_power, tuned.max_pitch, tuned.gearbox_ratio],
                               [c.rated_power, c.max_pitch, c.gearbox_ratio], rtol=1e-12)
    assert tuned.pitch_kp > 0 and tuned.pitch_ki > 0 and tuned.torque_kp > 0
    with pytest.raises(InputError):
        hc.VariableSpeedPitchController.from_turbine(t)
    with pytest.raises(InputError):
        c.replace(filter_order=3)


def test_low_pass_filters_are_exact_for_a_held_input():
    # first order: y(t) = u (1 − e^{−ω t}); second order: the step response of a damped oscillator
    w, zeta, t = 2 * math.pi * 0.4, 0.7, 0.3
    _, y1 = low_pass_step(jnp.zeros(2), 1.0, t, 0.4, zeta, 1)
    np.testing.assert_allclose(y1, 1 - math.exp(-w * t), rtol=1e-12)
    z = jnp.zeros(2)
    for _ in range(3):
        z, y2 = low_pass_step(z, 1.0, t / 3, 0.4, zeta, 2)
    wd = w * math.sqrt(1 - zeta**2)
    exact = 1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * t))
    np.testing.assert_allclose(y2, exact, rtol=1e-10)


# ------------------------------------------------------------------------------- closed loop
def test_region_1_tracks_the_optimal_tip_speed_ratio(rotor, ctrl):
    lam, _ = tuning.optimal_tip_speed_ratio(rotor.aero_torque, R, 8.0)
    out = _run(rotor, ctrl, 8.0, 0.7)
    # Ω settles where n_g K Ω²/η = Q: the optimum λ (the filter and smoothing cost < 0.1 %)
    np.testing.assert_allclose(out["tsr"][-1], lam, rtol=1e-3)
    np.testing.assert_allclose(out["generator_torque"][-1], ctrl.optimal_mode_gain * out["rotor_speed"][-1] ** 2, rtol=1e-3)
    assert np.max(np.abs(out["pitch"])) < 1e-6


def test_minimum_speed_region_holds_the_minimum_speed(rotor, ctrl):
    out = _run(rotor, ctrl, 4.5, 0.7)
    np.testing.assert_allclose(out["rotor_speed"][-1], MIN_SPEED, rtol=1e-4)
    assert out["generator_torque"][-1] < ctrl.optimal_mode_gain * MIN_SPEED**2


@pytest.mark.parametrize("constant_power", [False, True])
def test_region_3_holds_rated_speed_and_power(rotor, constant_power):
    c = _design(rotor, constant_power=constant_power)
    v = 16.0
    out = _run(rotor, c, v, RATED_SPEED * 0.98, float(_steady_pitch(rotor, v)) - 0.03)
    np.testing.assert_allclose(out["rotor_speed"][-1], RATED_SPEED, rtol=1e-5)
    np.testing.assert_allclose(out["power"][-1], RATED_POWER, rtol=1e-5)
    np.testing.assert_allclose(out["pitch"][-1], _steady_pitch(rotor, v), atol=math.radians(0.01))


def _damping_from_response(t, y):
    """ζ and f_n of the damped sinusoid A e^{−σt} sin(ω_d t + φ) + c fitted to y(t) (scipy)."""
    f = lambda t, a, s, w, ph, c: a * np.exp(-s * t) * np.sin(w * t + ph) + c  # noqa: E731
    p0 = [np.max(np.abs(y - y[-1])), 0.3, 2 * np.pi * 0.06, 0.0, y[-1]]
    (a, s, w, ph, c), _ = curve_fit(f, t, y, p0=p0, maxfev=20000)
    return s / math.hypot(s, w), math.hypot(s, w) / (2 * math.pi)


@pytest.mark.parametrize("constant_power", [False, True])
@pytest.mark.parametrize("zeta", [0.3, 0.7])
def test_pitch_loop_step_response_has_the_design_damping(rotor, zeta, constant_power):
    c = _design(rotor, constant_power=constant_power, zeta=zeta)
    for v in (14.0, 20.0):
        wind = np.where(TIME < 10.0, v, v + 0.1)
        out = _run(rotor, c, wind, RATED_SPEED, float(_steady_pitch(rotor, v)))
        m = TIME >= 10.0 + 2 * DT
        z, fn = _damping_from_response(TIME[m] - 10.0, out["rotor_speed"][m])
        assert abs(z - zeta) < 0.1, (v, z)
        assert abs(fn - 0.06) < 0.006, (v, fn)
        # settled: back within 0.1 % of rated speed at the end, no sustained oscillation
        assert np.max(np.abs(out["rotor_speed"][-200:] / RATED_SPEED - 1.0)) < 1e-3


def _sign_changes(x):
    """How often the rate of ``x`` changes sign, counting rates above 0.1 % of the largest."""
    d = np.diff(x)
    d = d[np.abs(d) > 1e-3 * np.max(np.abs(d))]
    return int(np.sum(np.diff(np.sign(d)) != 0))


def test_switching_across_rated_is_continuous_and_does_not_chatter(rotor, ctrl):
    # slow ramp 9 → 14 m/s over 80 s: region 2 → 2.5 → 3
    wind = np.linspace(9.0, 14.0, N_STEPS)
    lam, _ = tuning.optimal_tip_speed_ratio(rotor.aero_torque, R, 8.0)
    out = _run(rotor, ctrl, wind, float(lam) * 9.0 / R)
    q, th, om = out["generator_torque"], out["pitch"], out["rotor_speed"]
    q_r = RATED_POWER / (N_G * RATED_SPEED)
    assert out["pitch"][-1] > math.radians(3.0) and out["pitch"][200] < 1e-4
    # no jumps in torque: the steepest change is the torque PI closing region 2.5 (the ramp
    # crosses it, 11.06 → 11.4 m/s, in 5 s): 0.43 % of rated torque per 0.05 s sample
    assert np.max(np.abs(np.diff(q))) < 1e-2 * q_r
    # pitch: the steepest step is the release of the pitch integrator into region 3 (the pitch
    # loop's reference drops by ΔΩ over ~1 s): 0.18 deg per sample, below half the 8 deg/s limit
    assert np.max(np.abs(np.diff(th))) < 0.5 * float(ctrl.max_pitch_rate) * DT

    # no chatter: the torque and pitch rates change sign at most twice over the whole ramp
    # (one overshoot at the entry into region 3), counting only rates above 0.1 % of the largest
    assert _sign_changes(q) <= 2 and _sign_changes(th) <= 2, (_sign_changes(q), _sign_changes(th))
    # a PI loop under a ramp disturbance keeps a constant speed error, here 1.6 % of rated
    assert np.max(om) < 1.02 * RATED_SPEED
    # the commands are smooth functions of the measured speed across rated (finite slopes)
    state = ctrl.init(hc.Measurements(time=_f(0.0), rotor_speed=_f(RATED_SPEED), pitch=_f(0.0)))
    cmd = lambda om: ctrl.update(state, hc.Measurements(time=_f(0.0), rotor_speed=om, pitch=_f(0.0)), _f(DT))[0]  # noqa: E731
    grads = jax.vmap(jax.grad(lambda om: cmd(om).generator_torque))(jnp.linspace(0.95, 1.06, 111))
    assert np.all(np.isfinite(np.asarray(grads)))


GRAD_NAMES = ("pitch_kp", "pitch_ki")


@eqx.filter_jit
def _objective(params, ctrl, rotor, wind, omega0, pitch0):
    c = ctrl.replace(**params)
    out = hc.simulate(rotor, c, wind, _f(DT), omega0, pitch0)
    return jnp.stack([jnp.mean(out["power"]) / RATED_POWER,
                      jnp.mean((out["rotor_speed"] - RATED_SPEED) ** 2) / RATED_SPEED**2])


_objective_jac = eqx.filter_jit(jax.jacrev(_objective))


def _check_gradients(rotor, ctrl, wind, omega0, pitch0, rtol):
    params = {n: getattr(ctrl, n) for n in GRAD_NAMES}
    args = (ctrl, rotor, _f(wind), _f(omega0), _f(pitch0))
    jac = _objective_jac(params, *args)
    for n in GRAD_NAMES:
        assert np.all(np.isfinite(np.asarray(jac[n])))
        h = 1e-5 * float(params[n])
        fp = _objective({**params, n: params[n] + h}, *args)
        fm = _objective({**params, n: params[n] - h}, *args)
        fd = np.asarray((fp - fm) / (2 * h))
        np.testing.assert_allclose(np.asarray(jac[n]), fd, rtol=rtol, err_msg=n)


def test_closed_loop_gradients_wrt_pitch_gains_match_finite_differences(rotor, ctrl):
    # 25 s above rated with a 1 m/s gust: mean power and the speed error's mean square
    t = np.arange(500) * DT
    wind = np.where((t > 5.0) & (t < 15.0), 16.0, 15.0)
    _check_gradients(rotor, ctrl, wind, RATED_SPEED, float(_steady_pitch(rotor, 15.0)), 1e-4)
    # 25 s ramp 10 → 13.5 m/s: region 2 → 2.5 → 3, both set-point blends active
    _check_gradients(rotor, ctrl, np.linspace(10.0, 13.5, 500), 0.92, 0.0, 1e-4)


def test_controller_vmaps_over_gains(rotor, ctrl):
    kps = jnp.array([0.5, 1.0, 2.0]) * ctrl.pitch_kp
    wind = _f(np.where(TIME < 2.0, 15.0, 16.0))
    th0 = _f(_steady_pitch(rotor, 15.0))
    run = jax.jit(jax.vmap(lambda kp: hc.simulate(rotor, ctrl.replace(pitch_kp=kp), wind, _f(DT), _f(RATED_SPEED), th0)["rotor_speed"]))
    batched = np.asarray(run(kps))
    single = _run(rotor, ctrl.replace(pitch_kp=kps[2]), wind, RATED_SPEED, th0)["rotor_speed"]
    np.testing.assert_allclose(batched[2], single, rtol=1e-12)
    # a larger proportional gain holds the speed closer to rated
    dev = np.max(np.abs(batched - RATED_SPEED), axis=1)
    assert dev[0] > dev[1] > dev[2]


def test_free_rotor_adapter_closes_the_same_loop(rotor, ctrl):
    # the adapter a simulator calls (sample → hold → integrate the drivetrain rates → measured),
    # stepped here by explicit Euler, reproduces the reference loop of analytic_rotor.simulate
    loop = hc.FreeRotor(ctrl, rotor.rotor_inertia, rotor.drivetrain)
    wind = _f(np.where(TIME < 2.0, 15.0, 16.0))
    th0 = _f(_steady_pitch(rotor, 15.0))

    @jax.jit
    def run(wind):
        def step(carry, inputs):
            psi, om, ls = carry
            k, v = inputs
            cmd, ls = loop.sample(ls, k * DT, _f(DT))
            d_psi, d_om = loop.rates(om, rotor.aero_torque(v, om, cmd.pitch), cmd.generator_torque)
            psi, om = psi + DT * d_psi, om + DT * d_om
            return (psi, om, loop.measured(ls, om)), om

        ls0 = loop.init(0.0, RATED_SPEED, th0)
        (psi, _, _), om = jax.lax.scan(step, (_f(0.0), _f(RATED_SPEED), ls0), (jnp.arange(N_STEPS, dtype=float), wind))
        return psi, om

    psi, om = run(wind)
    ref = _run(rotor, ctrl, wind, RATED_SPEED, th0)["rotor_speed"]
    np.testing.assert_allclose(np.asarray(om)[:-1], ref[1:], rtol=1e-12)
    np.testing.assert_allclose(psi, DT * (RATED_SPEED + np.sum(ref[1:])), rtol=1e-12)
    np.testing.assert_allclose(loop.equivalent_inertia(), 1.56e8 + N_G**2 * 1500.5, rtol=1e-12)


def test_pitch_angle_and_rate_limits_hold_in_a_violent_gust(rotor, ctrl):
    # 12 → 30 m/s: the demand runs past 25 deg; the blades stop at the limit and never pitch
    # faster than 8 deg/s (the smooth saturations stay on the safe side of both)
    wind = np.where(TIME < 5.0, 12.0, 30.0)
    out = _run(rotor, ctrl, wind, RATED_SPEED, float(_steady_pitch(rotor, 12.0)))
    rate = np.diff(out["pitch"]) / DT
    assert np.max(out["pitch"]) <= float(ctrl.max_pitch)
    assert np.max(out["pitch"]) > float(ctrl.max_pitch) - math.radians(0.2)
    assert np.max(np.abs(rate)) <= float(ctrl.max_pitch_rate)
    assert np.max(np.abs(rate)) > 0.9 * float(ctrl.max_pitch_rate)


def test_minimum_speed_switch_is_continuous(rotor, ctrl):
    # ramp 5 → 8 m/s: region 1.5 (Ω_min, torque PI) → region 2 (K Ω²); the PI torque loop
    # follows the ramp's torque with a constant speed error a/(I ω_n²) ≈ 0.6 % of Ω_min
    wind = np.linspace(5.0, 8.0, N_STEPS)
    out = _run(rotor, ctrl, wind, MIN_SPEED)
    q, om = out["generator_torque"], out["rotor_speed"]
    lam, _ = tuning.optimal_tip_speed_ratio(rotor.aero_torque, R, 8.0)
    held = (wind > 5.5) & (wind < 6.5)  # below λ_opt Ω_min/R = 7.0 m/s: held at Ω_min
    assert np.max(np.abs(om[held] / MIN_SPEED - 1.0)) < 1e-2
    # at the end the K Ω_f² law is in charge (Ω_f the filtered speed; the rotor lags the ramp,
    # so λ is 3.5 % below λ_opt)
    np.testing.assert_allclose(q[-1], ctrl.optimal_mode_gain * out["rotor_speed_filtered"][-1] ** 2, rtol=1e-4)
    # no chatter (after the first 10 s: the start at K Ω_min² is more torque than 5 m/s gives,
    # and the speed first dips by 4 %): speed and torque rates change sign at most twice
    assert _sign_changes(om[200:]) <= 2 and _sign_changes(q[200:]) <= 2, (_sign_changes(om[200:]), _sign_changes(q[200:]))
    assert np.max(np.abs(np.diff(q[200:]))) < 1e-2 * np.max(q)


def test_second_order_actuator_keeps_the_design_damping(rotor):
    # the pole placement counts a second-order actuator as one lag 2 ζ_a/ω_a; 1.6 Hz, ζ_a = 0.8
    c = _design(rotor, zeta=0.7, actuator_order=2)
    v = 16.0
    wind = np.where(TIME < 10.0, v, v + 0.1)
    out = _run(rotor, c, wind, RATED_SPEED, float(_steady_pitch(rotor, v)))
    m = TIME >= 10.0 + 2 * DT
    z, fn = _damping_from_response(TIME[m] - 10.0, out["rotor_speed"][m])
    assert abs(z - 0.7) < 0.1 and abs(fn - 0.06) < 0.006, (z, fn)
    with pytest.raises(InputError):
        c.replace(actuator_order=3)


# ---- minimum pitch against the wind speed (region 1.5) -------------------------------------------
MIN_PITCH_WINDS = np.array([3.0, 4.0, 5.0, 6.0, 7.0, 9.0, 11.0])


def _heier_torque(v, om, th):
    """Q = ½ ρ π R² V³ C_P / Ω with Heier's full C_P(λ, θ) (the 0.035/(θ³ + 1) term kept, unlike
    :class:`AnalyticRotor`, whose simplified surface peaks at negative pitch): C_P-optimal pitch
    > 0 at high λ, as on a real rotor. The same at θ = 0, so K and λ_opt are those of ``rotor``."""
    lam, t = om * R / v, jnp.rad2deg(th)
    inv = 1.0 / (lam + 0.08 * t) - 0.035 / (t**3 + 1.0)
    cp = 0.5176 * (116.0 * inv - 0.4 * t - 5.0) * jnp.exp(-21.0 * inv) + 0.0068 * lam
    return 0.5 * tuning.RHO_AIR * math.pi * R**2 * v**3 * cp / om


def test_min_pitch_schedule_is_the_power_optimal_pitch_at_minimum_speed(rotor):
    """At Ω_min the table's pitch maximises C_P(λ = Ω_min R / V, θ): against a dense numpy search of
    Heier's formula; where the K Ω² balance runs faster than Ω_min the table is ``min_pitch``."""
    th = np.asarray(tuning.min_pitch_schedule(_heier_torque, MIN_PITCH_WINDS, MIN_SPEED, 0.0, math.radians(25.0)))
    grid = np.linspace(0.0, 15.0, 300001)  # deg
    for v, t in zip(MIN_PITCH_WINDS, th):
        ref = grid[np.argmax(_heier_cp_numpy(MIN_SPEED * R / v, grid))]
        assert abs(math.degrees(t) - ref) < 2e-3, (v, math.degrees(t), ref)
    assert math.degrees(th[0]) > 1.0  # λ = 18.7 at 3 m/s: pitching to feather gains power
    c = _design(rotor).with_min_pitch_schedule(_heier_torque, winds=MIN_PITCH_WINDS)
    table = np.asarray(c.min_pitch_table)
    lam, cp = tuning.optimal_tip_speed_ratio(rotor.aero_torque, R, 8.0)
    at_min = MIN_PITCH_WINDS < MIN_SPEED * R / float(lam)  # the K Ω² balance would run below Ω_min
    np.testing.assert_allclose(table[at_min], th[at_min], atol=1e-12)
    np.testing.assert_allclose(table[~at_min], 0.0, atol=0.0)
    np.testing.assert_allclose(np.asarray(c.min_pitch_at(_f(4.5))), np.interp(4.5, MIN_PITCH_WINDS, table), rtol=1e-12)


def test_min_pitch_follows_the_filtered_wind_speed(rotor):
    """The pitch limit is θ_min(V_f), V_f the first-order filter of the measured wind (time constant
    2 · 2π/Ω_r by default): at Ω_min below rated the demand sits on it. Against the exact discrete
    filter V_f,k = V₁ − (V₁ − V₀) e^{−k dt/τ}; without a wind measurement the controller refuses."""
    c = _design(rotor).with_min_pitch_schedule(_heier_torque, winds=MIN_PITCH_WINDS)
    tau = float(c.wind_filter_time)
    np.testing.assert_allclose(tau, 4.0 * math.pi / RATED_SPEED, rtol=1e-12)
    v0, v1, n = 3.0, 6.0, 400
    st = c.init(hc.Measurements(time=_f(0.0), rotor_speed=_f(MIN_SPEED), pitch=c.min_pitch_at(_f(v0)),
                                wind_speed=_f(v0)))

    def step(s, k):
        m = hc.Measurements(time=k * DT, rotor_speed=_f(MIN_SPEED), pitch=None, wind_speed=_f(v1))
        cmd, s = c.update(s, m, _f(DT))
        return s, cmd.pitch_demand

    _, demand = jax.lax.scan(step, st, jnp.arange(n, dtype=jnp.float64))
    v_f = v1 - (v1 - v0) * np.exp(-np.arange(1, n + 1) * DT / tau)
    expect = np.interp(v_f, MIN_PITCH_WINDS, np.asarray(c.min_pitch_table))
    np.testing.assert_allclose(np.asarray(demand), expect, atol=1e-4)
    assert expect[0] - expect[-1] > math.radians(0.5)  # the limit moved by more than half a degree
    with pytest.raises(InputError, match="wind"):
        c.update(st, hc.Measurements(time=_f(0.0), rotor_speed=_f(MIN_SPEED)), _f(DT))
    with pytest.raises(InputError):
        c.replace(min_pitch_table=None)
