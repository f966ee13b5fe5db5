"""Controller tuning: the optimal-mode gain, PI gains from a natural frequency and a damping ratio,
and the pitch gain schedule fitted from ∂Q/∂θ computed by ``jax.grad`` (thesis §3.11, appendix D).

Every function here is pure JAX and works for one turbine; ``vmap`` it for sweeps.

**The speed-loop model** (D.16, D.41–D.53). Write φ = ∫(Ω − Ω_sp) dt for the integrated speed
error and let a PI law move an input u (the pitch θ, or the generator torque Q_G) about its
set-point: ``u − u_sp = K_P φ̇ + K_I φ``. Linearising the drivetrain balance
``I Ω̇ = Q_net(Ω, u)`` (I = I_R + n_g² I_G) about the set-point gives::

    I φ̈ + (c₀ − b K_P) φ̇ − b K_I φ = 0,      b = ∂Q_net/∂u,   c₀ = −∂Q_net/∂Ω

so that ω_n² = −b K_I / I and 2 ζ ω_n I = c₀ − b K_P:
:func:`gains_from_frequency` returns ``K_I = ω_n² I / (−b)`` and ``K_P = (2 ζ ω_n I − c₀) / (−b)``.

* Pitch loop (region 3): b = ∂Q/∂θ < 0, c₀ = ∂(n_g Q_G/η)/∂Ω − ∂Q/∂Ω. This is D.62 and D.65
  (thesis 3.110–3.111) with the sign of D.61 kept (3.110 drops the minus of ∂Q/∂θ; with it K_I
  would come out negative). For constant power, n_g Q_G/η = P_G,r/(η Ω), so
  ∂(n_g Q_G/η)/∂Ω = −P_G,r/(η Ω_r²) (:func:`generator_load_slope`): it *reduces* the damping and
  K_P grows, K_P = (2 ζ ω_n I + P_G,r/(η Ω_r²) + ∂Q/∂Ω)/(−∂Q/∂θ). (Thesis 3.112 writes
  +P_G,r/Ω² for ∂Q_G/∂Ω and subtracts it in 3.111, i.e. the opposite sign; the sign here is the
  one that follows from D.59.) The thesis neglects ∂Q/∂Ω ("normally small"); pass it to include
  the aerodynamic damping.
* Torque loop (regions 1.5 and 2.5): b = −n_g/η, c₀ = −∂Q/∂Ω (neglected in the thesis):
  ``K_P^G = 2 η ζ ω_n I / n_g``, ``K_I^G = η ω_n² I / n_g`` — thesis 3.106–3.107 (D.33, D.36),
  which have n_g = 1.

**Gain scheduling** (3.113–3.118, D.66–D.69). ∂Q/∂θ along the rated-speed, rated-torque operating
line is fitted as ``∂Q/∂θ|₀ (1 + θ/K₁ + θ²/K₂)`` (3.117) and the gains are divided by the bracket:
``K_P(θ) = K_P,0 · GK(θ)``, ``K_I(θ) = K_I,0 · GK(θ)``, ``GK = 1/(1 + θ/K₁ + θ²/K₂)`` (D.69; 3.118
prints the bracket without the reciprocal). The schedule is stored as ``inv_k1 = 1/K₁`` [1/rad] and
``inv_k2 = 1/K₂`` [1/rad²] so that "no quadratic term" is 0, not ∞.

**The DTU 10 MW numbers of WT_general_properties.xlsx** (KP = 1.5, KI = 0.64, KK = 14°) are, in
this notation, K_P,0 [rad/(rad/s)], K_I,0 [rad/rad] and K₁ = KK with no quadratic term
(inv_k2 = 0): GK = 1/(1 + θ/KK), the gain halves at θ = KK. :func:`natural_frequency_from_gains`
inverts the design formulas: given ∂Q/∂θ|₀ from the steady BEM it gives the f_n and ζ those gains
correspond to (their ratio alone fixes ζ/ω_n = K_P/(2 K_I) = 1.17 s when c₀ = 0).
"""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

RHO_AIR = 1.225

TorqueFn = Callable[[Array, Array, Array], Array]
"""``torque(wind [m/s], rotor_speed [rad/s], pitch [rad]) -> aerodynamic torque [N m]``."""


def optimal_mode_gain(
    cp_opt, tsr_opt, rotor_radius, efficiency=1.0, gearbox_ratio=1.0, air_density=RHO_AIR
) -> Float[Array, ""]:
    """K of Q_G = K Ω² (thesis 3.99, D.11) [N m/(rad/s)²]: η ρ A R³ C_P,opt / (2 n_g λ_opt³).

    Ω is the rotor speed and Q_G the generator torque on its own shaft, so at the optimum
    n_g Q_G / η equals the aerodynamic torque ρ A R³ C_P Ω² / (2 λ³) (D.5).
    """
    area = jnp.pi * rotor_radius**2
    return efficiency * air_density * area * rotor_radius**3 * cp_opt / (2.0 * gearbox_ratio * tsr_opt**3)


def gains_from_frequency(f_n, zeta, inertia, input_gain, open_loop_damping=0.0):
    """PI gains ``(K_P, K_I)`` that give the speed loop the natural frequency ``f_n`` [Hz] and
    damping ratio ``zeta`` [-] (appendix D; the module docstring derives it).

    Args:
        inertia: I = I_R + n_g² I_G on the low-speed shaft [kg m²].
        input_gain: b = ∂Q_net/∂u, the change of the net shaft torque per unit of the controlled
            input (∂Q/∂θ for pitch [N m/rad]; −n_g/η for generator torque [-]). Must be < 0.
        open_loop_damping: c₀ = −∂Q_net/∂Ω [N m s/rad] of the plant without the controller.
    Returns:
        K_P [u/(rad/s)] and K_I [u/rad], for the law u − u_sp = K_P (Ω − Ω_sp) + K_I ∫(Ω − Ω_sp).
    """
    omega_n = 2.0 * jnp.pi * f_n
    ki = omega_n**2 * inertia / (-input_gain)
    kp = (2.0 * zeta * omega_n * inertia - open_loop_damping) / (-input_gain)
    return kp, ki


def gains_from_poles(f_n, zeta, inertia, input_gain, open_loop_damping=0.0, lags=()):
    """PI gains that put the closed loop's dominant pole pair at ``f_n`` [Hz], ``zeta`` [-] *with*
    first-order lags in the loop (the speed filter, the pitch actuator, a sample delay).

    With lag time constants T_j the characteristic equation of the loop of
    :func:`gains_from_frequency` becomes ``s (I s + c₀) Π_j (1 + T_j s) − b (K_P s + K_I) = 0``,
    which is *linear* in (K_P, K_I): asking that s* = −ζ ω_n + i ω_n √(1 − ζ²) be a root gives
    ``b (K_P s* + K_I) = N(s*)`` with N the first term, so
    ``K_P = Im N(s*) / (b Im s*)`` and ``K_I = Re N(s*)/b − K_P Re s*``. With no lags this is
    exactly :func:`gains_from_frequency` (appendix D). The remaining (fast) roots are left where
    they fall; :func:`closed_loop_poles` lists them all.

    Args:
        lags: time constants T_j [s] of the first-order lags in the loop, e.g.
            ``(1/(2π f_filter), actuator_time_constant, dt)``.
    """
    omega_n = 2.0 * jnp.pi * f_n
    s = omega_n * (-zeta + 1j * jnp.sqrt(1.0 - zeta**2))
    n = s * (inertia * s + open_loop_damping)
    for t in lags:
        n = n * (1.0 + t * s)
    kp = jnp.imag(n) / (input_gain * jnp.imag(s))
    ki = jnp.real(n) / input_gain - kp * jnp.real(s)
    return kp, ki


def closed_loop_poles(kp, ki, inertia, input_gain, open_loop_damping=0.0, lags=()):
    """All roots of ``s (I s + c₀) Π_j (1 + T_j s) − b (K_P s + K_I)`` (see :func:`gains_from_poles`)."""
    poly = jnp.array([inertia, open_loop_damping, 0.0])
    for t in lags:
        poly = jnp.convolve(poly, jnp.array([t, 1.0]))
    poly = poly.at[-2:].add(-input_gain * jnp.array([kp, ki]))
    return jnp.roots(poly, strip_zeros=False)


def natural_frequency_from_gains(kp, ki, inertia, input_gain, open_loop_damping=0.0):
    """The inverse of :func:`gains_from_frequency`: ``(f_n [Hz], zeta [-])`` of the closed loop."""
    omega_n = jnp.sqrt(-input_gain * ki / inertia)
    zeta = (open_loop_damping - input_gain * kp) / (2.0 * omega_n * inertia)
    return omega_n / (2.0 * jnp.pi), zeta


def torque_gains(f_n, zeta, inertia, efficiency=1.0, gearbox_ratio=1.0, dq_domega=0.0):
    """Generator-torque PI gains (thesis 3.106–3.107 with the gearbox ratio restored).

    Returns ``(K_P^G [N m/(rad/s)], K_I^G [N m/rad])`` acting on the rotor-speed error and giving
    generator torque on the generator shaft. ``dq_domega`` = ∂Q/∂Ω (neglected in the thesis).
    """
    return gains_from_frequency(f_n, zeta, inertia, -gearbox_ratio / efficiency, -dq_domega)


def generator_load_slope(rated_power, rated_rotor_speed, efficiency=1.0, constant_power=False):
    """∂(n_g Q_G/η)/∂Ω at rated speed [N m s/rad]: 0 for constant torque, −P_G,r/(η Ω_r²) for
    constant (electrical) power ``rated_power`` (thesis 3.112 with the sign of D.59)."""
    slope = -rated_power / (efficiency * rated_rotor_speed**2)
    return jnp.where(constant_power, slope, 0.0 * slope)


def pitch_gains(f_n, zeta, inertia, dq_dtheta, *, load_slope=0.0, dq_domega=0.0):
    """Pitch PI gains (D.62, D.65; thesis 3.110–3.111, 3.115–3.116 at θ = 0).

    Args:
        dq_dtheta: ∂Q/∂θ at the design point [N m/rad] (< 0 above rated); use ∂Q/∂θ|₀ for the
            unscheduled gains K_P,0 and K_I,0.
        load_slope: ∂(n_g Q_G/η)/∂Ω (:func:`generator_load_slope`).
        dq_domega: ∂Q/∂Ω (aerodynamic damping; 0 reproduces the thesis).
    Returns:
        ``(K_P [rad/(rad/s)], K_I [rad/rad])``.
    """
    return gains_from_frequency(f_n, zeta, inertia, dq_dtheta, load_slope - dq_domega)


def schedule_factor(pitch, inv_k1, inv_k2):
    """GK(θ) = 1 / (1 + θ/K₁ + θ²/K₂) (D.69), with ``inv_k1 = 1/K₁``, ``inv_k2 = 1/K₂``."""
    return 1.0 / (1.0 + pitch * inv_k1 + pitch**2 * inv_k2)


@eqx.filter_jit
def steady_pitch(torque: TorqueFn, wind, rotor_speed, target_torque, pitch_lo, pitch_hi, n_iter=40):
    """Pitch θ in [pitch_lo, pitch_hi] at which ``torque(wind, rotor_speed, θ) = target_torque``,
    on the feathering side (∂Q/∂θ < 0). Safeguarded Newton (bisection when a Newton step leaves
    the bracket), a fixed number of iterations, so it jits and vmaps.

    Returns ``pitch_lo`` where even ``pitch_lo`` gives less than the target (below rated).
    """
    f = lambda th: torque(wind, rotor_speed, th) - target_torque  # noqa: E731
    df = jax.grad(f)
    lo = jnp.asarray(pitch_lo, dtype=jnp.result_type(float))
    hi = jnp.asarray(pitch_hi, dtype=lo.dtype)

    def body(_, carry):
        a, b, th = carry
        val, slope = f(th), df(th)
        newton = th - val / jnp.where(slope < 0.0, slope, -1.0)
        ok = (slope < 0.0) & (newton > a) & (newton < b)
        # keep the root bracketed: f(a) > 0 > f(b)
        a = jnp.where(val > 0.0, th, a)
        b = jnp.where(val > 0.0, b, th)
        th_new = jnp.where(ok, newton, 0.5 * (a + b))
        th_new = jnp.clip(th_new, a, b)
        return a, b, th_new

    _, _, th = jax.lax.fori_loop(0, n_iter, body, (lo, hi, 0.5 * (lo + hi)))
    return jnp.where(f(lo) > 0.0, th, lo)


class GainSchedule(eqx.Module):
    """Result of :func:`fit_gain_schedule`.

    Attributes:
        dq_dtheta_0: ∂Q/∂θ at θ = 0 of the fit, ∂Q/∂θ|₀ [N m/rad].
        inv_k1: 1/K₁ [1/rad]; inv_k2: 1/K₂ [1/rad²] (thesis 3.117).
        wind: the wind speeds sampled [m/s].
        pitch: steady pitch at rated speed and torque for each wind [rad].
        dq_dtheta: ∂Q/∂θ there, from ``jax.grad`` of the torque [N m/rad].
        dq_domega: ∂Q/∂Ω there [N m s/rad] (the aerodynamic damping, for information).
        above_rated: which samples are above rated (the ones the fit uses).
    """

    dq_dtheta_0: Float[Array, ""]
    inv_k1: Float[Array, ""]
    inv_k2: Float[Array, ""]
    wind: Float[Array, " n"]
    pitch: Float[Array, " n"]
    dq_dtheta: Float[Array, " n"]
    dq_domega: Float[Array, " n"]
    above_rated: Float[Array, " n"]


@eqx.filter_jit
def fit_gain_schedule(
    torque: TorqueFn, winds, rated_rotor_speed, rated_aero_torque, pitch_lo, pitch_hi, quadratic=True,
    min_fit_pitch=None, wake: str | None = None,
) -> GainSchedule:
    """Fit ∂Q/∂θ = ∂Q/∂θ|₀ (1 + θ/K₁ + θ²/K₂) (3.117) along the above-rated operating line.

    For each wind speed the steady pitch that gives ``rated_aero_torque`` at ``rated_rotor_speed``
    is found (:func:`steady_pitch`); ∂Q/∂θ there is ``jax.grad`` of ``torque`` — no table. The
    samples above rated are fitted by least squares on the relative error with a quadratic (``quadratic=False``: a
    straight line, inv_k2 = 0, like the DTU 10 MW's single KK).

    Args:
        torque: ``torque(wind, rotor_speed, pitch) -> Q`` [N m], differentiable in pitch; the
            project's steady BEM, or any analytic model.
        winds: wind speeds to sample [m/s] (cover rated to cut-out).
        rated_aero_torque: P_G,r / (η Ω_r) [N m].
        min_fit_pitch: fit only the samples whose steady pitch is at least this [rad]. With the
            equilibrium-wake BEM ∂Q/∂θ vanishes at the C_P-optimal pitch (θ ≈ 0 at rated), which
            the form 1 + θ/K₁ + θ²/K₂ cannot follow; HAWCStab2 avoids it with the frozen-wake
            derivative. Default: all above-rated samples.
        wake: None (default) differentiates ``torque`` as given. ``"frozen"`` or
            ``"equilibrium"`` is passed to it as the keyword ``wake`` for the derivatives ∂Q/∂θ and
            ∂Q/∂Ω only (the steady pitch is found with ``torque`` as given): ``torque`` must then
            accept it, like :func:`steady_torque`. ``"frozen"``: the frozen-wake aerodynamic gain
            (induced velocities held at equilibrium), which HAWCStab2 gives and the DTU
            controller's KK1, KK2 were fitted from; ``"equilibrium"``: the quasi-static gain of
            the BEM equilibrium, which vanishes near rated (fine pitch).
    """
    winds = jnp.asarray(winds)
    th = jax.vmap(lambda v: steady_pitch(torque, v, rated_rotor_speed, rated_aero_torque, pitch_lo, pitch_hi))(winds)
    if wake is None:
        q_d = torque
    elif wake in ("frozen", "equilibrium"):
        def q_d(v, om, p):
            return torque(v, om, p, wake=wake)
    else:
        raise ValueError(f"wake must be None, 'frozen' or 'equilibrium', got {wake!r}")
    dqdth = jax.vmap(jax.grad(q_d, argnums=2), in_axes=(0, None, 0))(winds, rated_rotor_speed, th)
    dqdom = jax.vmap(jax.grad(q_d, argnums=1), in_axes=(0, None, 0))(winds, rated_rotor_speed, th)
    q_lo = jax.vmap(torque, in_axes=(0, None, None))(winds, rated_rotor_speed, pitch_lo)
    above = (q_lo >= rated_aero_torque).astype(winds.dtype)
    if min_fit_pitch is not None:
        above = above * (th >= min_fit_pitch).astype(winds.dtype)
    ones = jnp.ones_like(th)
    cols = [ones, th, th**2] if quadratic else [ones, th]
    # relative least squares (rows divided by |∂Q/∂θ|): the gains go as 1/∂Q/∂θ, so a relative
    # error of the fit is the relative error of the loop's ω_n² — weight every sample alike.
    w = above / jnp.abs(jnp.where(above > 0, dqdth, 1.0))
    a = jnp.stack(cols, axis=-1) * w[:, None]
    coef = jnp.linalg.lstsq(a, dqdth * w)[0]
    inv_k2 = coef[2] / coef[0] if quadratic else 0.0 * coef[0]
    return GainSchedule(coef[0], coef[1] / coef[0], inv_k2, winds, th, dqdth, dqdom, above)


@eqx.filter_jit
def min_pitch_schedule(torque: TorqueFn, winds, rotor_speed, pitch_lo, pitch_hi, n_grid=61, n_newton=12,
                       grid_hi=None):
    """The pitch that maximises the aerodynamic power ``torque(V, Ω, θ) Ω`` at each wind of
    ``winds`` [m/s] and the fixed rotor speed ``rotor_speed`` [rad/s] (the minimum rotor speed),
    limited to [``pitch_lo``, ``pitch_hi``] [rad]: the minimum-pitch schedule of region 1.5.

    A grid over [``pitch_lo``, ``grid_hi``] (default ``pitch_lo`` + 15°) picks the best point, then
    Newton on ∂Q/∂θ = 0 with ``jax.grad`` (safeguarded: only steps that keep ∂²Q/∂θ² < 0, inside the
    grid cell's neighbours). At Ω fixed the power is Q Ω, so this is the C_P-optimal pitch at the
    tip-speed ratio Ω R / V — how HAWCStab2's ``.opt`` (pitch > 0 at 5–6 m/s on the DTU 10 MW) and
    the ROSCO toolbox's below-rated minimum pitch are made. Returns pitch [rad], shape of ``winds``.
    """
    winds = jnp.asarray(winds)
    lo = jnp.asarray(pitch_lo, dtype=winds.dtype)
    top = lo + jnp.deg2rad(15.0) if grid_hi is None else jnp.asarray(grid_hi, dtype=winds.dtype)
    grid = jnp.linspace(0.0, 1.0, n_grid) * (top - lo) + lo
    cell = (top - lo) / (n_grid - 1)

    def one(v):
        q = lambda th: torque(v, rotor_speed, th)  # noqa: E731
        vals = jax.vmap(q)(grid)
        th0 = grid[jnp.argmax(vals)]
        d1 = jax.grad(q)
        d2 = jax.grad(d1)

        def body(_, th):
            step = d1(th) / jnp.where(d2(th) < 0.0, d2(th), -1.0)
            return jnp.clip(th - step, jnp.maximum(th0 - cell, lo), th0 + cell)

        th = jax.lax.fori_loop(0, n_newton, body, th0)
        return jnp.clip(th, lo, pitch_hi)

    return jax.vmap(one)(winds)


def steady_torque(turbine, polars=None, **options) -> TorqueFn:
    """``torque(wind, rotor_speed, pitch, wake="equilibrium") -> Q`` [N m] of the project's steady
    BEM of the rigid rotor (:func:`harpy_jax.aero.steady.steady_state`, uniform axial wind), with
    the keyword ``wake`` (``"equilibrium"`` or ``"frozen"``) that :func:`fit_gain_schedule` passes.
    ``options`` go to ``steady_state`` (``tilt``, ``tip_loss``, ...)."""
    from ..aero.steady import steady_state, turbine_section_polars

    sp = turbine_section_polars(turbine) if polars is None else polars

    def torque(wind, rotor_speed, pitch, wake="equilibrium"):
        return steady_state(turbine, wind, rotor_speed, pitch, polars=sp, wake=wake, **options).torque_Nm

    return torque


@eqx.filter_jit
def optimal_tip_speed_ratio(torque: TorqueFn, rotor_radius, wind, pitch=0.0, tsr_lo=2.0, tsr_hi=14.0,
                            air_density=RHO_AIR, n_grid=241, n_newton=20):
    """(λ_opt, C_P,opt) at ``pitch``: the maximum over λ of C_P = Q Ω / (½ ρ π R² V³) at wind
    ``wind`` (a grid search, then Newton on dC_P/dλ with ``jax.grad``)."""
    def cp(lam):
        omega = lam * wind / rotor_radius
        return torque(wind, omega, pitch) * omega / (0.5 * air_density * jnp.pi * rotor_radius**2 * wind**3)

    grid = jnp.linspace(tsr_lo, tsr_hi, n_grid)
    lam0 = grid[jnp.argmax(jax.vmap(cp)(grid))]
    d1 = jax.grad(cp)
    d2 = jax.grad(d1)

    def body(_, lam):
        step = d1(lam) / jnp.where(d2(lam) < 0.0, d2(lam), -1.0)
        return jnp.clip(lam - step, tsr_lo, tsr_hi)

    lam = jax.lax.fori_loop(0, n_newton, body, lam0)
    return lam, cp(lam)
