"""The free rotor: drivetrain balance, closed loop below and above rated, gradients.

A DTU 10 MW resampled to a few sections, rigid, short runs (the whole file is meant to stay near
a minute on a free core). References: the drivetrain balance D.16 / 3.101 in closed form, the
rated power and speed of the turbine (WT_general_properties.xlsx: 10 MW, 9.6 rpm), the
project's independent steady BEM (:mod:`harpy_jax.aero.steady`), central finite differences.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.control import AbstractController, Commands, FreeRotor, VariableSpeedPitchController
from harpy_jax.sim.case import Case
from harpy_jax.sim.model import SimState, initial_state, step
from harpy_jax.sim.simulate import build, run, with_sections

N_SEC = 7


@pytest.fixture(scope="module")
def small():
    return with_sections(hj.load_turbine("dtu_10mw"), N_SEC)


def _closed(turbine, case, controller=None):
    model, op = build(turbine, case)
    if controller is None:
        controller = VariableSpeedPitchController.from_turbine(turbine, tsr_opt=7.5, cp_opt=0.4679)
    op = eqx.tree_at(lambda o: o.control, op, FreeRotor.from_turbine(turbine, controller),
                     is_leaf=lambda x: x is None)
    return model, op


class _ConstantTorque(AbstractController):
    """Test controller: a fixed generator torque and pitch, no memory."""

    torque: jax.Array
    pitch: jax.Array

    def init(self, measurements, generator_torque=None):
        return jnp.zeros(())

    def update(self, state, measurements, dt):
        z = 0.0 * measurements.rotor_speed
        return Commands(generator_torque=self.torque + z, pitch=self.pitch + z, pitch_demand=self.pitch + z,
                        pitch_rate=z, rotor_speed_filtered=measurements.rotor_speed), state


@pytest.mark.parametrize("integrator", ["rk4", "newmark"])
def test_drivetrain_without_aerodynamics_is_exact(small, integrator):
    """Blades of zero chord (no aerodynamic torque) and a constant generator torque: Ω̇ = −n_g Q_G/(η I) with
    I = I_R + n_g² I_G (D.16), so Ω falls linearly and ψ is the exact parabola (RK4 integrates a
    polynomial of degree 2 exactly, and so does the trapezoidal rule of the Newmark step for the
    azimuth and Ω)."""
    case = Case(duration=1.0, rotor_speed=0.9, tilt=0.0, cone=0.0, dynamic_stall=False, integrator=integrator)
    q_g = 2.0e5
    model, op = _closed(small, case, _ConstantTorque(jnp.asarray(q_g), jnp.asarray(0.0)))
    model = eqx.tree_at(lambda m: m.turbine.planform.chord, model, 0.0 * model.turbine.planform.chord)
    z = jnp.zeros((3, N_SEC))
    s0 = SimState(t=jnp.zeros(()), azimuth=jnp.zeros(()), inflow=model.bem.inflow.init_state(jnp.zeros((3, N_SEC, 3))),
                  stall=z, q=jnp.zeros((0,)), qd=jnp.zeros((0,)), rotor_speed=jnp.asarray(0.9),
                  control=op.control.init(0.0, 0.9, 0.0))
    n = 40
    s1, out, _ = jax.jit(lambda s: run(model, s, op, n))(s0)
    d = small.drivetrain
    inertia = float(hj.control.rotor_inertia(small)) + float(d.gearbox_ratio) ** 2 * float(d.generator_inertia)
    acc = -float(d.gearbox_ratio) * q_g / (float(d.efficiency) * inertia)
    t = n * case.dt
    np.testing.assert_allclose(float(s1.rotor_speed), 0.9 + acc * t, rtol=1e-13)
    psi = (0.9 * t + 0.5 * acc * t**2) % (2 * math.pi)
    np.testing.assert_allclose(float(s1.azimuth), psi, rtol=1e-12)
    assert float(jnp.max(jnp.abs(out["shaft_torque"]))) == 0.0
    np.testing.assert_allclose(np.asarray(out["electrical_power"]),
                               q_g * float(d.gearbox_ratio) * np.asarray(out["rotor_speed"]), rtol=1e-14)


STEP_START = 0.5  # [s] the wind of the runner's schedule ramps from V₀ to V₁ over 0.5–1.0 s
N_RUN = 1000  # 20 s


@pytest.fixture(scope="module")
def loop_runner(small):
    """One compiled 20 s closed-loop run, reused for several winds, steps and starting speeds:
    ``go(V₀, V₁, factor)``, wind V₀ ramped to V₁ over 0.5–1.0 s (V₀ = V₁: steady), the rotor started
    at ``factor`` times the operating point of V₀."""
    case = Case(duration=10.0, wind_speed=8.0, tilt=0.0, cone=0.0,
                wind_series=((0.0, STEP_START, STEP_START + 0.5), (8.0, 8.0, 8.0), False))
    model, op = _closed(small, case)

    @jax.jit
    def go(wind_speed, wind_after, omega_factor):
        o = eqx.tree_at(lambda x: x.wind.speed.value, op, jnp.stack([wind_speed, wind_speed, wind_after]))
        s0 = initial_state(model, o)
        s0 = eqx.tree_at(lambda s: s.rotor_speed, s0, s0.rotor_speed * omega_factor)
        _, out, _ = run(model, s0, o, N_RUN)
        return s0, out

    return model, op, go


@pytest.mark.slow  # 15-25 s: moved out of the default run to keep it under 15 min on 2 cores
def test_closed_loop_below_rated_holds_the_k_omega2_balance(small, loop_runner):
    """At 8 m/s the initial operating point is the K Ω² balance n_g K Ω²/η = Q(Ω) (3.98, D.16)
    and the loop holds it; the aerodynamic torque there equals the independent steady BEM's at the
    same Ω and pitch within 0.5 %; started 3 % fast the rotor returns towards it."""
    from harpy_jax.aero.steady import steady_state

    model, op, go = loop_runner
    s0, out = go(8.0, 8.0, 1.0)
    omega = np.asarray(out["rotor_speed"])
    om0 = float(s0.rotor_speed)
    ctrl = op.control.controller
    d = small.drivetrain
    assert np.ptp(omega) < 1e-3 * om0  # settled from the start
    lam = om0 * float(small.rotor.tip_radius) / 8.0
    assert 7.0 < lam < 8.0  # near the design λ 7.5 of the xlsx
    om_end = float(np.mean(omega[-100:]))
    q_aero = float(np.mean(out["shaft_torque"][-100:]))
    q_gen = float(np.mean(out["generator_torque"][-100:]))
    np.testing.assert_allclose(q_gen, float(ctrl.optimal_mode_gain) * om_end**2, rtol=1e-4)
    np.testing.assert_allclose(float(d.gearbox_ratio) * q_gen / float(d.efficiency), q_aero, rtol=1e-3)
    pitch = float(np.mean(out["pitch"]))
    assert abs(pitch) < 1e-3
    ref = steady_state(small, 8.0, om_end, pitch)  # rigid, axial, no tilt or cone (as the case)
    np.testing.assert_allclose(q_aero, float(ref.torque_Nm), rtol=5e-3)
    # a rotor started 3 % fast decelerates towards the balance
    _, out2 = go(8.0, 8.0, 1.03)
    dev = np.abs(np.asarray(out2["rotor_speed"]) - om0)
    assert dev[-1] < 0.8 * dev[0]
    assert np.all(np.diff(dev) <= 1e-12)


def test_closed_loop_above_rated_holds_rated_power_and_speed(small, loop_runner):
    """At 16 m/s: mean electrical power within 1 % of 10 MW, Ω within 1 % of 9.6 rpm, pitch off
    its minimum; started 3 % fast the pitch loop brings the speed back."""
    model, op, go = loop_runner
    s0, out = go(16.0, 16.0, 1.0)
    p_rated = float(small.controller.rated_power)
    om_r = float(small.controller.rated_rotor_speed)
    np.testing.assert_allclose(p_rated, 10e6, rtol=1e-9)
    np.testing.assert_allclose(om_r, 9.6 * math.pi / 30, rtol=1e-3)
    np.testing.assert_allclose(np.mean(out["electrical_power"]), p_rated, rtol=1e-2)
    np.testing.assert_allclose(np.mean(out["rotor_speed"]), om_r, rtol=1e-2)
    assert math.radians(5.0) < float(np.mean(out["pitch"])) < math.radians(20.0)
    _, out2 = go(16.0, 16.0, 1.03)
    om = np.asarray(out2["rotor_speed"])
    assert abs(om[-1] - om_r) < 0.5 * abs(om[0] - om_r)
    assert float(np.max(out2["pitch"])) > float(np.mean(out["pitch"]))  # it pitched to feather


def test_step_11_to_12_with_the_dtu_gains_recovers_without_a_limit_cycle(small, loop_runner):
    """The step 11 → 12 m/s with the DTU 10 MW controller defaults (WT_general_properties.xlsx: KP
    1.5, KI 0.64, KK 14°, a schedule of the frozen-wake kind): within 15 s of the step the rotor
    speed is within 2 % of rated (9.6 rpm) and stays there, settled (< 0.5 % peak to peak, no
    sustained oscillation), and the pitch never runs towards feather beyond 2° above HAWCStab2's
    steady 4.10° at 12 m/s (dtu10mw.opt). The tuned loop is checked the same way (slow test below)."""
    _, _, go = loop_runner
    _, out = go(11.0, 12.0, 1.0)
    om, pitch = np.asarray(out["rotor_speed"]), np.asarray(out["pitch"])
    om_r = float(small.controller.rated_rotor_speed)
    t = np.arange(N_RUN) * 0.02
    after = t >= STEP_START + 15.0
    assert np.all(np.abs(om[after] / om_r - 1.0) < 0.02)
    assert np.ptp(om[after]) < 0.005 * om_r
    assert 0.0 < float(np.max(pitch)) < math.radians(4.10 + 2.0)


@pytest.mark.slow  # 15-25 s: moved out of the default run to keep it under 15 min on 2 cores
def test_prescribed_mode_has_no_free_rotor_state(small):
    """Without ``control`` the state and the step are the prescribed ones: no rotor-speed or loop
    leaves, no drivetrain channels, Ω from the schedule."""
    case = Case(duration=1.0, tilt=0.0, cone=0.0, dynamic_stall=False)
    model, op = build(small, case)
    assert op.control is None
    s0 = initial_state(model, op)
    assert s0.rotor_speed is None and s0.control is None
    s1, (out, _) = step(model, s0, op)
    assert s1.rotor_speed is None and s1.control is None
    assert "generator_torque" not in out and float(out["rotor_speed"]) == 0.673


@pytest.mark.slow  # ~60 s of compile; the default suite stays under 15 min (experiment 012 measures the figure)
def test_gradient_of_mean_power_wrt_pitch_kp_matches_central_differences(small):
    """d(mean electrical power)/d(K_P) over 1 s at 16 m/s, the rotor started 2 % fast, by
    jax.grad through the controller (its state in the scan) and the coupled RK4 steps, against central differences
    (float64)."""
    case = Case(duration=1.0, wind_speed=16.0, tilt=0.0, cone=0.0, dynamic_stall=False)
    model, op0 = _closed(small, case)

    s0 = jax.jit(lambda o: initial_state(model, o))(op0)  # K_P does not enter the steady point
    s0 = eqx.tree_at(lambda s: s.rotor_speed, s0, s0.rotor_speed * 1.02)

    def f(kp):
        op = eqx.tree_at(lambda o: o.control.controller.pitch_kp, op0, kp)
        _, out, _ = run(model, s0, op, 25)
        return jnp.mean(out["electrical_power"])

    kp0 = jnp.asarray(float(op0.control.controller.pitch_kp))
    g = float(jax.jit(jax.grad(f))(kp0))
    fj = jax.jit(f)
    h = 1e-4 * float(kp0)
    fd = (float(fj(kp0 + h)) - float(fj(kp0 - h))) / (2 * h)
    assert np.isfinite(g) and g < 0.0  # more gain: more pitch, less power
    np.testing.assert_allclose(g, fd, rtol=1e-5)


def test_case_file_control_and_wind_series(tmp_path, small):
    """[control] and the step/ramp winds of a case file, read strictly and built into the
    operation (free rotor, scheduled wind)."""
    from harpy_jax._errors import InputError
    from harpy_jax.sim.case import read_case
    from harpy_jax.sim.model import ScheduledShear

    p = tmp_path / "c.toml"
    p.write_text('[wind]\nkind = "step"\ntimes = [0.0, 10.0, 20.0]\nspeeds = [8.0, 9.0, 10.0]\n'
                 '[control]\ncontroller = "dtu_10mw"\ntorque_damping = 0.6\n')
    c = read_case(p)
    assert c.wind_series == ((0.0, 10.0, 20.0), (8.0, 9.0, 10.0), True) and c.wind_speed == 8.0
    assert c.control == "dtu_10mw" and dict(c.control_options) == {"torque_damping": 0.6}
    model, op = build(small, c)
    assert isinstance(op.wind, ScheduledShear)
    assert [float(op.wind.hub_speed(t)) for t in (-1.0, 0.0, 9.99, 10.0, 15.0, 25.0)] == [8.0, 8.0, 8.0, 9.0, 9.0, 10.0]
    ref = VariableSpeedPitchController.from_turbine(small, tsr_opt=7.5, cp_opt=0.4679, torque_damping=0.6)
    np.testing.assert_allclose(float(op.control.controller.torque_kp), float(ref.torque_kp), rtol=1e-14)
    np.testing.assert_allclose(float(op.control.controller.pitch_kp), float(small.controller.kp), rtol=1e-14)
    p.write_text('[wind]\nkind = "ramp"\nstart_speed = 8.0\nend_speed = 20.0\nstart_time = 10.0\nend_time = 110.0\n')
    c = read_case(p)
    assert c.control == "none" and c.wind_series == ((10.0, 110.0), (8.0, 20.0), False)
    _, op = build(small, c)
    assert op.control is None
    np.testing.assert_allclose(float(op.wind.hub_speed(60.0)), 14.0, rtol=1e-14)
    bad = {
        '[wind]\nkind = "gust"\n': "wind.kind",
        '[wind]\nkind = "step"\ntimes = [0.0]\n': "wind.speeds",
        '[wind]\nkind = "step"\ntimes = [0.0, 1.0]\nspeeds = [8.0]\n': "wind.times/speeds",
        '[wind]\nkind = "ramp"\nspeed = 8.0\n': "wind.speed",
        '[wind]\nkind = "ramp"\nstart_speed = 8.0\nend_speed = 9.0\nstart_time = 5.0\nend_time = 5.0\n': "wind.end_time",
        '[control]\ncontroller = "rosco"\n': "control.controller",
        '[control]\ncontroller = "dtu_10mw"\npitch_gain = 1.0\n': "control.pitch_gain",
        '[control]\ntorque_damping = 0.7\n': "control.controller",
        '[control]\ncontroller = "dtu_10mw"\nconstant_power = 1\n': "control.constant_power",
    }
    for text, field in bad.items():
        p.write_text(text)
        with pytest.raises(InputError, match=field.replace(".", r"\.")):
            read_case(p)


@pytest.mark.parametrize("induction, a_ct", [("thesis", "glauert"), ("hawc2", "hawc2"), ("hawc2_yaw", "hawc2")])
def test_case_file_tuned_controller_asks_for_the_induction_s_relation(small, monkeypatch, induction, a_ct):
    """The wiring of the test below, quickly: ``controller_of`` asks ``steady_torque`` for the
    momentum relation of the case's induction (``steady_a_ct``)."""
    from harpy_jax.control import tuning
    from harpy_jax.sim.simulate import controller_of

    class _Asked(Exception):
        pass

    def fake(turbine, polars=None, **options):
        raise _Asked(options)

    monkeypatch.setattr(tuning, "steady_torque", fake)
    case = Case(control="dtu_10mw", control_options=(("pitch_frequency_hz", 0.06),), induction=induction)
    with pytest.raises(_Asked) as asked:
        controller_of(small, case)
    assert asked.value.args[0] == {"a_ct": a_ct}


@pytest.mark.slow
def test_case_file_tuned_controller_uses_the_induction_s_steady_relation(small):
    """A case's tuned pitch controller (``[control] pitch_frequency_hz``) is fitted on the steady
    BEM with the momentum relation of the case's induction (``steady_a_ct``), as experiments 003
    and 004 do: with ``induction = "hawc2"`` its gains and schedule equal ``tuned_for`` on
    ``steady_torque(a_ct="hawc2")`` and differ from the thesis relation's."""
    from harpy_jax.control.tuning import steady_torque
    from harpy_jax.sim.simulate import controller_of

    opts = (("pitch_frequency_hz", 0.06), ("pitch_damping", 0.7))
    got = {ind: controller_of(small, Case(control="dtu_10mw", control_options=opts, induction=ind)).controller
           for ind in ("thesis", "hawc2")}
    ref = VariableSpeedPitchController.tuned_for(small, steady_torque(small, a_ct="hawc2"), pitch_frequency=0.06,
                                                 pitch_damping=0.7, dt=Case().dt, torque_frequency=0.05,
                                                 torque_damping=0.7)
    for field in ("pitch_kp", "pitch_ki", "inv_k1", "inv_k2"):
        np.testing.assert_allclose(float(getattr(got["hawc2"], field)), float(getattr(ref, field)), rtol=1e-12,
                                   err_msg=field)
    assert abs(float(got["hawc2"].inv_k1) / float(got["thesis"].inv_k1) - 1) > 1e-3


def test_generated_shaft_row_is_the_rotor_side_of_a_two_mass_drivetrain():
    """The generated equations' θ_sy row carries Ω̇ as −M_θsy,· Ω̇ (ψ̈ and θ̈_sy enter as a sum),
    its diagonal mass is the rotor's inertia (:func:`rotor_inertia`, blades + hub, to 0.5 %) and
    its stiffness the shaft spring g_sy: so the free rotor with θ_sy active integrates only the
    generator side (no double counting of I_R)."""
    from harpy_jax.control import rotor_inertia
    from harpy_jax.sim.structure import flexible_kinematics
    from harpy_jax.structure import _generated as gen

    t = hj.load_turbine("dtu_10mw")
    kin, _ = flexible_kinematics(t, 0.02, omega=0.673)
    j = gen.N_MODES * 3 + gen.TOWER_DOFS.index("theta_sy")
    assert j in kin.active
    q0 = jnp.zeros((kin.n_dof,))
    sm = jax.jit(lambda omd: gen.system_matrices(q0, q0, jnp.asarray(0.673), omd, jnp.asarray(0.3), kin.params,
                                                 kin.integrals))
    m, _, k, f0 = sm(jnp.asarray(0.0))
    f1 = sm(jnp.asarray(1.0))[3]
    np.testing.assert_allclose(np.asarray(f1 - f0), -np.asarray(m[j]), rtol=1e-9, atol=1e-6 * float(m[j, j]))
    np.testing.assert_allclose(float(m[j, j]), float(rotor_inertia(t)), rtol=5e-3)
    np.testing.assert_allclose(float(k[j, j]), float(kin.params.g_sy), rtol=1e-12)


@pytest.mark.slow
def test_operating_point_derivatives_match_central_differences(small):
    """The initial operating point is differentiable (implicit-function step on the bisection's
    root): dΩ₀/dK and dΩ₀/d(chord scale) and those of Q_G,0 at 8 m/s equal central differences."""
    from harpy_jax.sim.model import operating_point

    model, op = _closed(small, Case(wind_speed=8.0, tilt=0.0, cone=0.0))

    def f(k, chord):
        o = eqx.tree_at(lambda o: o.control.controller.optimal_mode_gain, op, k)
        m = eqx.tree_at(lambda m: m.turbine.planform.chord, model, model.turbine.planform.chord * chord)
        om, th, q = operating_point(m, o)
        return jnp.stack([om, q])

    k0, c0 = jnp.asarray(float(op.control.controller.optimal_mode_gain)), jnp.asarray(1.0)
    fj = jax.jit(f)
    jk, jc = jax.jit(jax.jacfwd(f, argnums=(0, 1)))(k0, c0)
    hk, hc = 1e-4 * float(k0), 1e-5
    fd_k = (np.asarray(fj(k0 + hk, c0)) - np.asarray(fj(k0 - hk, c0))) / (2 * hk)
    fd_c = (np.asarray(fj(k0, c0 + hc)) - np.asarray(fj(k0, c0 - hc))) / (2 * hc)
    assert float(jk[0]) < 0.0 < float(jc[0])  # a larger K slows the rotor; more chord speeds it up
    np.testing.assert_allclose(np.asarray(jk), fd_k, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(jc), fd_c, rtol=1e-5)


@pytest.mark.slow
def test_step_11_to_12_recovers_rated_speed_without_a_limit_cycle(small):
    """The step 11 → 12 m/s (1-s ramp, as experiment 004) with the pitch loop tuned from the steady
    BEM (:meth:`VariableSpeedPitchController.tuned_for`, 0.06 Hz, ζ 0.7, frozen-wake schedule): the
    rotor speed is back within 2 % of rated (9.6 rpm, WT_general_properties.xlsx) within 15 s of the
    step and stays there with no sustained oscillation, the pitch never overshooting towards feather
    by more than 2° beyond its steady value (independent steady BEM: the pitch giving the rated
    torque at 12 m/s). (It approaches that value slowly, over ~1 min: below the loop frequency the
    rotor answers with the equilibrium-wake gain, ~half the frozen one at 4.5°; the speed error
    meanwhile is < 1 %.) ~40 s of compilation: slow. The same loop tuned on
    the equilibrium-wake derivative (K₁ ≈ 0.6°: ~10× the gain at fine pitch) is the failure this
    guards against: a pitch limit cycle through 0–25° with the speed 30 % off."""
    from harpy_jax.control.tuning import steady_pitch, steady_torque

    dt, t_step, duration = 0.02, 1.0, 20.0
    case = Case(duration=duration, dt=dt, wind_speed=11.0, tilt=0.0, cone=0.0,
                wind_series=((0.0, t_step, t_step + 1.0), (11.0, 11.0, 12.0), False))
    model, op = build(small, case)
    torque = steady_torque(small)
    winds = jnp.arange(11.0, 25.5, 2.0)
    ctrls = {wake: VariableSpeedPitchController.tuned_for(small, torque, winds=winds, dt=dt, wake=wake)
             for wake in ("frozen", "equilibrium")}

    @eqx.filter_jit
    def go(ctrl):
        o = eqx.tree_at(lambda x: x.control, op, FreeRotor.from_turbine(small, ctrl), is_leaf=lambda x: x is None)
        _, out, _ = run(model, initial_state(model, o), o, case.n_steps)
        return out["rotor_speed"], out["pitch"]

    om_r = float(small.controller.rated_rotor_speed)
    np.testing.assert_allclose(om_r * 30 / math.pi, 9.6, rtol=1e-3)
    t = np.arange(case.n_steps) * dt
    om, pitch = (np.asarray(x) for x in go(ctrls["frozen"]))
    after = t >= t_step + 15.0
    assert np.all(np.abs(om[after] / om_r - 1.0) < 0.02)
    assert np.ptp(om[after]) < 0.005 * om_r  # no sustained oscillation: settled to < 0.5 % p2p
    c = small.controller
    th_12 = float(steady_pitch(torque, 12.0, om_r, c.rated_power / (small.drivetrain.efficiency * om_r),
                               0.0, math.radians(25.0)))
    assert 0.0 < float(np.max(pitch)) < th_12 + math.radians(2.0)  # no overshoot towards feather
    om_eq, pitch_eq = (np.asarray(x) for x in go(ctrls["equilibrium"]))
    assert np.max(np.abs(om_eq[after] / om_r - 1.0)) > 0.1 and float(np.max(pitch_eq)) > math.radians(15.0)


@pytest.mark.slow
def test_minimum_pitch_table_in_the_closed_loop_at_5_m_s(small):
    """With the minimum-pitch table (C_P-optimal pitch at 6 rpm, the DTU controller's wptable) the
    free rotor at 5 m/s starts and stays at Ω_min with the table's pitch (the simulator passes the
    hub wind as the measurement), and its aerodynamic power is that of the independent steady BEM
    there (1 %; measured −0.50 %: at λ = 11.2 the annuli are heavily loaded, where the simulator's
    and the steady BEM's induction solutions differ most; 8 m/s agrees to 0.5 %, test above), and
    more than the steady BEM's at 0° (what the loop held before: HAWCStab2's .opt pitches to 1.52°
    at 5 m/s). One compilation (~1 min): slow."""
    from harpy_jax.aero.steady import steady_state
    from harpy_jax.control.tuning import steady_torque

    ctrl = VariableSpeedPitchController.from_turbine(small, tsr_opt=7.5, cp_opt=0.4679)
    ctrl = ctrl.with_min_pitch_schedule(steady_torque(small))
    case = Case(duration=10.0, wind_speed=5.0, tilt=0.0, cone=0.0)
    model, op = _closed(small, case, ctrl)
    s0, out, _ = jax.jit(lambda o: run(model, initial_state(model, o), o, 250))(op)
    th_5 = float(ctrl.min_pitch_at(5.0))
    assert th_5 > math.radians(1.0)
    om_min = float(small.controller.min_rotor_speed)
    np.testing.assert_allclose(np.asarray(out["rotor_speed"]), om_min, rtol=2e-3)
    np.testing.assert_allclose(np.asarray(out["pitch"]), th_5, atol=math.radians(0.01))
    p = float(np.mean(out["aero_power"][-50:]))
    om = float(np.mean(out["rotor_speed"][-50:]))
    np.testing.assert_allclose(p, float(steady_state(small, 5.0, om, th_5).power_W), rtol=1e-2)
    assert p > 1.05 * float(steady_state(small, 5.0, om, 0.0).power_W)  # the BEM gains 10.6 % (7 sections)
