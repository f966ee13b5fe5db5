"""Closed-loop figures of the controller on the analytic rotor (a toy plant, not the turbine model).

Plant: :class:`harpy_jax.control.AnalyticRotor` — Heier's C_P(λ, θ) surface on a rigid rotor with
the DTU 10 MW's radius, rotor inertia (blades + hub from the turbine), drivetrain and ratings.
Controller: :meth:`VariableSpeedPitchController.tuned_for` — gains from a natural frequency and a
damping ratio, schedule fitted from ``jax.grad`` of the torque.

Measures:

* ``damping``: for design ζ ∈ {0.3, 0.5, 0.7} (f_n = 0.06 Hz), constant torque and constant power,
  small wind steps (+0.1 m/s) at 13, 16, 20 and 24 m/s: ζ and f_n estimated by a least-squares fit
  of A e^{−σt} sin(ω_d t + φ) + c to the rotor speed after the step;
* ``steps``: a staircase 12 → 14 → … → 24 m/s (2 m/s steps every 40 s): the time after each step
  until the speed stays within 2 % of rated, the largest overshoot;
* ``gradients``: d(mean power)/d(K_P) and d(std of rotor speed)/d(K_I) over a 60 s run in a
  synthetic turbulent wind (random-phase Kaimal-like spectrum, mean 15 m/s, TI 10 %), ``jax.grad``
  against central finite differences.

Usage: ``python experiments/010_control_analytic_rotor.py [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

import harpy_jax.control as hc  # noqa: E402
from harpy_jax import load_turbine  # noqa: E402
from harpy_jax.control import tuning  # noqa: E402

DT = 0.05
# Heier's surface needs 24.4 deg at 24 m/s (the DTU 10 MW about 21 deg): the toy plant gets 30 deg
# of pitch range so that the steps at 24 m/s do not run into the DTU's 25 deg limit
MAX_PITCH = math.radians(30.0)


def damping_from_response(t, y):
    f = lambda t, a, s, w, ph, c: a * np.exp(-s * t) * np.sin(w * t + ph) + c  # noqa: E731
    p0 = [np.max(np.abs(y - y[-1])), 0.3, 2 * np.pi * 0.06, 0.0, y[-1]]
    (a, s, w, ph, c), _ = curve_fit(f, t, y, p0=p0, maxfev=20000)
    return s / math.hypot(s, w), math.hypot(s, w) / (2 * math.pi)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)
    t0 = time.time()
    turb = load_turbine("dtu_10mw")
    rotor = hc.AnalyticRotor(radius=turb.rotor.tip_radius, rotor_inertia=hc.rotor_inertia(turb), drivetrain=turb.drivetrain)
    c = turb.controller
    omega_r, p_r = float(c.rated_rotor_speed), float(c.rated_power)
    q_r = p_r / (float(turb.drivetrain.efficiency) * omega_r)
    sim = eqx.filter_jit(hc.simulate)

    def steady_pitch(v):
        return float(tuning.steady_pitch(rotor.aero_torque, v, omega_r, q_r, 0.0, MAX_PITCH))

    def design(zeta, constant_power):
        return hc.VariableSpeedPitchController.tuned_for(
            turb, rotor.aero_torque, pitch_frequency=0.06, pitch_damping=zeta, constant_power=constant_power, dt=DT,
            max_pitch=MAX_PITCH, wake=None,  # Heier's C_P surface has no wake to freeze
        )

    # -- damping from small steps
    n = 1600
    t = np.arange(n) * DT
    damping = []
    for constant_power in (False, True):
        for zeta in (0.3, 0.5, 0.7):
            ctrl = design(zeta, constant_power)
            for v in (13.0, 16.0, 20.0, 24.0):
                wind = jnp.asarray(np.where(t < 10.0, v, v + 0.1))
                out = sim(rotor, ctrl, wind, DT, jnp.asarray(omega_r), jnp.asarray(steady_pitch(v)))
                m = t >= 10.0 + 2 * DT
                z, fn = damping_from_response(t[m] - 10.0, np.asarray(out["rotor_speed"])[m])
                damping.append(dict(constant_power=constant_power, design_zeta=zeta, design_f_hz=0.06, wind_m_s=v,
                                    zeta=z, f_hz=fn))
                print(f"cp={constant_power!s:5} ζ_design={zeta} V={v:5.1f}: ζ={z:.3f} f={fn:.4f} Hz")

    # -- staircase of 2 m/s steps
    ctrl = design(0.7, False)
    levels = np.arange(12.0, 25.0, 2.0)
    seg = int(40.0 / DT)
    wind = np.repeat(levels, seg)
    out = sim(rotor, ctrl, jnp.asarray(wind), DT, jnp.asarray(omega_r), jnp.asarray(steady_pitch(12.0)))
    om = np.asarray(out["rotor_speed"]) / omega_r
    steps = []
    for k in range(1, len(levels)):
        s = om[k * seg:(k + 1) * seg]
        outside = np.nonzero(np.abs(s - 1.0) > 0.02)[0]
        settle = 0.0 if outside.size == 0 else (outside[-1] + 1) * DT
        steps.append(dict(from_m_s=float(levels[k - 1]), to_m_s=float(levels[k]), settle_2pct_s=float(settle),
                          max_overshoot=float(np.max(s) - 1.0)))
        print(f"step {levels[k-1]:.0f}->{levels[k]:.0f} m/s: within 2 % after {settle:.2f} s, overshoot {np.max(s)-1:.4f}")

    # -- gradients over a 60 s turbulent run
    rng = np.random.default_rng(0)
    nt = int(60.0 / DT)
    f = np.fft.rfftfreq(nt, DT)[1:]
    l_u, v_mean, ti = 340.2, 15.0, 0.10
    psd = 4 * l_u / v_mean / (1 + 6 * f * l_u / v_mean) ** (5 / 3)  # Kaimal shape, normalised below
    amp = np.sqrt(psd) * np.exp(2j * np.pi * rng.random(f.size))
    u = np.fft.irfft(np.concatenate([[0.0], amp]), nt)
    wind = jnp.asarray(v_mean + ti * v_mean * u / np.std(u))
    th0 = jnp.asarray(steady_pitch(float(wind[0])))

    def objective(kp, ki):
        o = hc.simulate(rotor, ctrl.replace(pitch_kp=kp, pitch_ki=ki), wind, DT, jnp.asarray(omega_r), th0)
        return jnp.mean(o["power"]), jnp.std(o["rotor_speed"])

    j = jax.jit(objective)
    g_p = jax.jit(jax.grad(lambda kp, ki: objective(kp, ki)[0], argnums=0))(ctrl.pitch_kp, ctrl.pitch_ki)
    g_s = jax.jit(jax.grad(lambda kp, ki: objective(kp, ki)[1], argnums=1))(ctrl.pitch_kp, ctrl.pitch_ki)
    h_p, h_i = 1e-5 * ctrl.pitch_kp, 1e-5 * ctrl.pitch_ki
    fd_p = (j(ctrl.pitch_kp + h_p, ctrl.pitch_ki)[0] - j(ctrl.pitch_kp - h_p, ctrl.pitch_ki)[0]) / (2 * h_p)
    fd_s = (j(ctrl.pitch_kp, ctrl.pitch_ki + h_i)[1] - j(ctrl.pitch_kp, ctrl.pitch_ki - h_i)[1]) / (2 * h_i)
    gradients = dict(
        dmean_power_dkp=float(g_p), dmean_power_dkp_fd=float(fd_p), rel_err_power=float(abs(g_p / fd_p - 1)),
        dstd_speed_dki=float(g_s), dstd_speed_dki_fd=float(fd_s), rel_err_speed=float(abs(g_s / fd_s - 1)),
    )
    print("gradients:", gradients)
    result = dict(
        plant="AnalyticRotor (Heier C_P, DTU 10 MW radius/inertia/drivetrain)",
        gains=dict(pitch_kp=float(ctrl.pitch_kp), pitch_ki=float(ctrl.pitch_ki), pitch_kp_aero=float(ctrl.pitch_kp_aero),
                   pitch_ki_aero=float(ctrl.pitch_ki_aero), inv_k1=float(ctrl.inv_k1), inv_k2=float(ctrl.inv_k2),
                   torque_kp=float(ctrl.torque_kp), torque_ki=float(ctrl.torque_ki),
                   optimal_mode_gain=float(ctrl.optimal_mode_gain)),
        damping=damping, steps=steps, gradients=gradients,
        max_abs_zeta_error=float(max(abs(d["zeta"] - d["design_zeta"]) for d in damping)),
        wall_s=time.time() - t0,
    )
    print(f"max |ζ − ζ_design| = {result['max_abs_zeta_error']:.3f}; wall {result['wall_s']:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return result


if __name__ == "__main__":
    main()
