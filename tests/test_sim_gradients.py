"""Gradients through the simulation against central finite differences (float64, 1e-4 relative).

Families (issue 7 item 5, issue 4's gradient figure):

* blade design — chord scale, twist offset (rigid, prescribed speed, dynamic inflow and stall on);
* structure — stiffness scale and mass scale (flexible, prescribed speed; the modal model is
  rebuilt inside the trace, :func:`harpy_jax.tune.plant.realise`);
* controller gains — pitch K_P, K_I, torque K_P, K (closed loop, free rotor);
* finiteness across controller region switches (a wind that crosses rated: the torque and pitch
  loops hand over within the run);
* issue 4: ``jax.grad`` of the mean power over 20 s with respect to pitch and a chord scale factor
  (slow; also ``experiments/013_sim_gradients.py``).

Reference: the central difference (f(p + h) − f(p − h)) / 2h of the same float64 simulation with
h = 1e-5 relative (truncation ≈ h² f'''/6, rounding ≈ 1e-16/h: both far below 1e-4).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.sim.simulate import build, with_sections
from harpy_jax.tune import Cases, Design, Plant, simulate_cases
from harpy_jax.tune.cases import appendix_d_controller
from harpy_jax.sim.model import Schedule, ScheduledShear
from harpy_jax.wind import PowerLawShear

REL = 1e-4

# Every test here compiles a reverse-mode simulation (1–5 min of XLA compile on the shared 2-core
# machine): all are marked slow; run them with ``-m slow``.


def _cases(tb, speed, omega, pitch, n_steps, *, closed_loop=False, ramp=None):
    """One case; ``ramp = (t1, v1)``: the hub wind goes linearly from ``speed`` at 0 to v1 at t1."""
    f = lambda v: jnp.asarray([v], jnp.float64)  # noqa: E731
    if ramp is None:
        wind = PowerLawShear(speed=f(speed), ref_height=f(float(tb.rotor.hub_height)), exponent=f(0.2), yaw=f(0.0))
    else:
        sched = Schedule(time=jnp.asarray([[0.0, ramp[0]]]), value=jnp.asarray([[speed, ramp[1]]]))
        wind = ScheduledShear(speed=sched, ref_height=f(float(tb.rotor.hub_height)), exponent=f(0.2), yaw=f(0.0))
    return Cases(wind=wind, rotor_speed=f(omega), pitch=f(pitch), n_steps=n_steps, closed_loop=closed_loop)


def central_fd(f, x, h):
    return (f(x + h) - f(x - h)) / (2.0 * h)


def _check(grad, fd, name):
    assert np.isfinite(grad), name
    assert grad == pytest.approx(fd, rel=REL), f"{name}: grad {grad:.10g} vs central FD {fd:.10g}"


@pytest.mark.slow
def test_design_gradients_rigid_chord_and_twist():
    tb = with_sections(hj.load_turbine("dtu_10mw"), 7)
    model, _ = build(tb, hj.thesis_case("1.4", duration=1.0, flexible=False, dt=0.05))
    plant = Plant.make(model)
    cases = _cases(tb, 9.0, 0.8, 0.0, 20)

    @jax.jit
    def f(x):  # x = (chord_scale, twist_offset)
        d = eqx.tree_at(lambda d: (d.chord_scale, d.twist_offset), Design.identity(), (x[0], x[1]))
        out = simulate_cases(eqx.tree_at(lambda p: p.design, plant, d), cases)
        return jnp.mean(out["aero_power"]) / 1e6

    x0 = jnp.asarray([1.0, 0.0])
    g = jax.jit(jax.grad(f))(x0)
    for i, (name, h) in enumerate([("chord_scale", 1e-5), ("twist_offset", 1e-5)]):
        e = jnp.zeros(2).at[i].set(1.0)
        fd = float(central_fd(lambda t: f(x0 + t * e), 0.0, h))
        _check(float(g[i]), fd, name)


@pytest.mark.slow
def test_structure_gradients_flexible_stiffness_and_mass():
    """Stiffness and mass scale of the flexible blade (prescribed speed, 1 s)."""
    tb = with_sections(hj.load_turbine("dtu_10mw"), 7)
    model, _ = build(tb, hj.thesis_case("2.0", duration=1.0, dt=0.02))
    plant = Plant.make(model, rebuild_structure=True)
    cases = _cases(tb, 9.0, 0.8, 0.0, 25)

    @jax.jit
    def f(x):  # x = (stiffness_scale, mass_scale)
        d = eqx.tree_at(lambda d: (d.stiffness_scale, d.mass_scale), Design.identity(), (x[0], x[1]))
        out = simulate_cases(eqx.tree_at(lambda p: p.design, plant, d), cases)
        return jnp.mean(out["aero_power"]) / 1e6 + jnp.mean(out["tip_flap"])

    x0 = jnp.asarray([1.0, 1.0])
    g = jax.jit(jax.grad(f))(x0)
    for i, name in enumerate(["stiffness_scale", "mass_scale"]):
        e = jnp.zeros(2).at[i].set(1.0)
        fd = float(central_fd(lambda t: f(x0 + t * e), 0.0, 1e-5))
        _check(float(g[i]), fd, name)


def _controller_f(tb, model, cases, names):
    ctrl = appendix_d_controller(tb)
    plant = Plant.make(model, ctrl)
    ref = jnp.asarray([float(getattr(ctrl, n)) for n in names])

    def f(x):  # relative factors on the gains
        c = eqx.tree_at(lambda c: tuple(getattr(c, n) for n in names), ctrl, tuple(x[i] * ref[i] for i in range(len(names))))
        out = simulate_cases(eqx.tree_at(lambda p: p.controller, plant, c), cases)
        om_r = ctrl.rated_rotor_speed
        return (jnp.mean(out["electrical_power"]) / 1e7 + 10.0 * jnp.mean(((out["rotor_speed"] - om_r) / om_r) ** 2)
                + jnp.mean(out["pitch"]))

    return jax.jit(f)


@pytest.mark.slow
def test_controller_gain_gradients_closed_loop():
    """Pitch K_P, K_I, torque K_P and K: closed loop above rated in a sheared wind (1.5 s), the
    simulator's free rotor from its steady operating point, the wind ramping 14 → 16 m/s."""
    tb = with_sections(hj.load_turbine("dtu_10mw"), 5)
    model, _ = build(tb, hj.thesis_case("1.4", duration=1.0, flexible=False, dt=0.05))
    om_r = float(tb.controller.rated_rotor_speed)
    cases = _cases(tb, 14.0, om_r, 0.0, 30, closed_loop=True, ramp=(1.5, 16.0))
    names = ["pitch_kp", "pitch_ki", "torque_kp", "optimal_mode_gain"]
    f = _controller_f(tb, model, cases, names)
    x0 = jnp.ones(len(names))
    g = jax.jit(jax.grad(f))(x0)
    for i, name in enumerate(names):
        e = jnp.zeros(len(names)).at[i].set(1.0)
        fd = float(central_fd(lambda t: f(x0 + t * e), 0.0, 1e-5))
        if name in ("torque_kp", "optimal_mode_gain"):
            # above rated the torque loop is saturated at rated torque: its gains act only through
            # the smooth limits; the derivative is tiny and compared absolutely
            assert abs(float(g[i]) - fd) <= REL * max(abs(fd), float(jnp.max(jnp.abs(g)))), name
        else:
            _check(float(g[i]), fd, name)


@pytest.mark.slow
def test_gradients_finite_across_region_switches():
    """The torque loop saturates and the pitch loop takes over within the run; every gain's
    gradient is finite: the simulator's free rotor from its steady point at 10.5 m/s (below
    rated) in a wind ramping to 15 m/s in 2 s."""
    tb = with_sections(hj.load_turbine("dtu_10mw"), 5)
    model, _ = build(tb, hj.thesis_case("1.0", duration=1.0, flexible=False, dt=0.05))
    om_r = float(tb.controller.rated_rotor_speed)
    cases = _cases(tb, 10.5, om_r, 0.0, 60, closed_loop=True, ramp=(2.0, 15.0))
    names = ["pitch_kp", "pitch_ki", "torque_kp", "torque_ki", "optimal_mode_gain", "inv_k1", "speed_shift"]
    f = _controller_f(tb, model, cases, names)
    g = jax.jit(jax.grad(f))(jnp.ones(len(names)))
    assert np.all(np.isfinite(np.asarray(g))), dict(zip(names, np.asarray(g)))
    # the run really crosses regions: pitch leaves its minimum and the speed passes rated
    ctrl = appendix_d_controller(tb)
    out = eqx.filter_jit(simulate_cases)(Plant.make(model, ctrl), cases)
    pitch = np.asarray(out["pitch"][0])
    om = np.asarray(out["rotor_speed"][0])
    assert pitch[0] < math.radians(0.2) and pitch.max() > math.radians(1.0)
    assert np.all(np.isfinite(om))


@pytest.mark.slow
def test_issue4_mean_power_gradient_20s_pitch_and_chord():
    """Issue 4: d(mean power over 20 s)/d(pitch) and /d(chord scale), case 1.4 rigid, the ae
    file's 40 sections, as the issue states it (experiments/013 measures the same). With 20
    resampled sections this point sits next to a kink of the piecewise-linear polars: the central
    difference of d/dθ is −0.76852 (h = 1e-4), −0.76856 (1e-5), −0.768661 (1e-6), −0.768661 (1e-7)
    against AD's −0.768661, so an h = 1e-5 difference straddles the kink there (1.3e-4 off)."""
    tb = hj.load_turbine("dtu_10mw")
    model, _ = build(tb, hj.thesis_case("1.4", duration=20.0, flexible=False))
    plant = Plant.make(model)
    base = _cases(tb, 8.0, 0.673, 0.0, 1000)

    @jax.jit
    def f(x):  # (pitch [rad], chord scale)
        c = eqx.tree_at(lambda c: c.pitch, base, jnp.reshape(x[0], (1,)))
        d = eqx.tree_at(lambda d: d.chord_scale, Design.identity(), x[1])
        return jnp.mean(simulate_cases(eqx.tree_at(lambda p: p.design, plant, d), c)["aero_power"]) / 1e6

    x0 = jnp.asarray([0.0, 1.0])
    g = jax.jit(jax.grad(f))(x0)
    for i, name in enumerate(["pitch", "chord_scale"]):
        e = jnp.zeros(2).at[i].set(1.0)
        fd = float(central_fd(lambda t: f(x0 + t * e), 0.0, 1e-5))
        _check(float(g[i]), fd, name)
