"""Building batches of cases: turbulent seeds at mean wind speeds, the baseline controller, plants.

* :func:`turbulent_cases` — one Mann box per (wind speed, seed) (IEC normal turbulence model,
  :func:`harpy_jax.wind.mann.iec_mann_parameters`, class ``i_ref``), advected at the mean speed,
  with the start-up pitch of the steady rotor at rated speed and rated aerodynamic torque
  (:func:`harpy_jax.control.tuning.steady_pitch` on the steady BEM) so the closed loop starts near
  its operating point.
* :func:`appendix_d_controller` — the DTU 10 MW's DTU-Basic gains (HAWCStab2-tuned per appendix D
  at 0.06 Hz / ζ 0.7: K_P = 1.06713 rad/(rad/s), K_I = 0.242445 rad/rad, KK1 = 11.4°,
  KK2 = 402.9 deg², DTU_10MW_RWT_v9 htc, see experiments/011) on the project's
  :class:`~harpy_jax.control.VariableSpeedPitchController` (K from λ = 7.5, C_P = 0.4679; torque PI
  at 0.05 Hz / 0.7).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ..control import VariableSpeedPitchController
from ..control.drivetrain import rotor_inertia
from ..wind import TurbulentWind
from ..wind.boxfile import WindBox
from ..wind.mann import iec_mann_parameters, mann_box
from .objective import Cases

APPENDIX_D = dict(pitch_kp=1.06713, pitch_ki=0.242445, kk1_deg=11.4, kk2_deg2=402.9)


def appendix_d_controller(turbine, **overrides) -> VariableSpeedPitchController:
    """The baseline controller (module docstring)."""
    kw = dict(
        tsr_opt=7.5, cp_opt=0.4679,
        pitch_kp=APPENDIX_D["pitch_kp"], pitch_ki=APPENDIX_D["pitch_ki"],
        inv_k1=1.0 / math.radians(APPENDIX_D["kk1_deg"]),
        inv_k2=1.0 / (APPENDIX_D["kk2_deg2"] * math.radians(1.0) ** 2),
    )
    kw.update(overrides)
    c = VariableSpeedPitchController.from_turbine(turbine, **kw)
    f = lambda x: jnp.asarray(x, jnp.result_type(float))  # noqa: E731
    return jax.tree_util.tree_map(f, c)


def rated_pitch(turbine, speeds, n_iter: int = 30) -> np.ndarray:
    """Steady pitch [rad] at rated rotor speed and rated aerodynamic torque for each wind speed
    (bisection on the host over the jit-compiled steady BEM torque; min pitch below rated)."""
    from ..aero.steady import steady_state, turbine_section_polars

    sp = turbine_section_polars(turbine)
    c, d = turbine.controller, turbine.drivetrain
    q_aero = float(c.rated_power / (d.efficiency * c.rated_rotor_speed))
    torque = jax.jit(lambda v, th: steady_state(turbine, v, c.rated_rotor_speed, th, polars=sp).torque_Nm)
    out = []
    for v in speeds:
        lo, hi = float(c.min_pitch), float(c.max_pitch)
        if float(torque(float(v), lo)) <= q_aero:
            out.append(lo)
            continue
        for _ in range(n_iter):
            mid = 0.5 * (lo + hi)
            if float(torque(float(v), mid)) > q_aero:
                lo = mid
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return np.asarray(out)


def turbulent_cases(turbine, speeds, seeds, *, duration: float, dt: float, spinup: float = 0.0,
                    i_ref: float = 0.14, box_dx: float | None = None, ny: int = 16, nz: int = 16,
                    closed_loop: bool = True, checkpoint: str = "segments", segment=None,
                    shear_exponent: float = 0.2) -> Cases:
    """One case per (speed, seed) pair: ``speeds`` and ``seeds`` of equal length (host lists).

    The boxes span the rotor (ny × nz points over 1.1 D) and share one grid: long enough for
    the fastest case's run (periodic in x beyond), ``box_dx`` (default max(U_max · 0.25 s,
    length/1024)); each is scaled to the IEC σ_u of its mean speed.
    """
    speeds = [float(v) for v in speeds]
    seeds = [int(s) for s in seeds]
    if len(speeds) != len(seeds):
        raise ValueError("turbulent_cases: speeds and seeds of equal length")
    dtype = jnp.result_type(turbine.planform.span)
    diam = 2.0 * float(turbine.rotor.tip_radius)
    hub = float(turbine.rotor.hub_height)
    dy = 1.1 * diam / (ny - 1)
    vmax = max(speeds)
    length = vmax * (duration + 5.0)
    dx = box_dx or max(vmax * 0.25, length / 1024)
    nx = int(2 ** math.ceil(math.log2(max(16.0, length / dx))))
    boxes = []
    for v, s in zip(speeds, seeds):
        mp = iec_mann_parameters(i_ref, v, hub)
        uvw = np.asarray(mann_box(jax.random.PRNGKey(s), mp.alpha_eps, nx=nx, ny=ny, nz=nz, dx=dx, dy=dy, dz=dy,
                                  L=float(mp.L), gamma=float(mp.gamma), dtype=jnp.float32), np.float64)
        # scaled to the IEC NTM σ_u = I_ref (0.75 U + 5.6) (thesis 5.6)
        boxes.append((uvw * (i_ref * (0.75 * v + 5.6) / np.std(uvw[0])), dx))
    dx = boxes[0][1]
    box = WindBox(uvw=jnp.asarray(np.stack([b[0] for b in boxes]), dtype), dx=dx, dy=dy, dz=dy)
    n = len(speeds)
    wind = TurbulentWind(
        box=box, speed=jnp.asarray(speeds, dtype), hub_height=jnp.full((n,), hub, dtype),
        exponent=jnp.full((n,), shear_exponent, dtype), scale=jnp.ones((n,), dtype),
        ramp_time=jnp.full((n,), min(5.0, 0.5 * duration), dtype), x_center=jnp.zeros((n,), dtype),
        y_ref=jnp.zeros((n,), dtype),
    )
    c = turbine.controller
    pitch = rated_pitch(turbine, speeds)
    return Cases(
        wind=wind, rotor_speed=jnp.full((n,), float(c.rated_rotor_speed), dtype), pitch=jnp.asarray(pitch, dtype),
        n_steps=int(round(duration / dt)), spinup_steps=int(round(spinup / dt)), closed_loop=closed_loop,
        checkpoint=checkpoint, segment=segment,
    )


__all__ = ["APPENDIX_D", "appendix_d_controller", "rated_pitch", "rotor_inertia", "turbulent_cases"]
