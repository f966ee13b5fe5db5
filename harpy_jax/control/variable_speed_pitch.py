"""Variable-speed, pitch-regulated controller for regions 1–3 (thesis §3.11, appendix D).

Control laws, all on the filtered rotor speed Ω_f (a first- or second-order low-pass of the
measured low-speed-shaft speed, corner ``filter_frequency``):

* **Region 1 (optimal tip-speed ratio)**: Q_G = K Ω_f² (3.98), K from 3.99/D.11
  (:func:`harpy_jax.control.tuning.optimal_mode_gain`).
* **Minimum speed (region 1.5)**: a PI torque controller on Ω_f − Ω_min whose output is limited to
  [0, K Ω_f²]; above Ω_min it winds up against the upper limit, so the torque is K Ω_f².
* **Speed-limited region (2.5)**: a second PI torque controller on Ω_f − Ω_ref,Q whose output is
  limited to [Q_1, Q_hi], Q_1 the output of the first one and Q_hi the rated torque (constant
  torque) or P_G,r/(n_g Ω_f) (constant power, capped at ``max_generator_torque``) — 3.106–3.107.
  Below rated speed it sits on its lower limit, so the torque is Q_1.
* **Region 3**: a gain-scheduled PI pitch controller on Ω_f − Ω_ref,θ,
  θ_d = x_θ + K_P(θ) e, dx_θ/dt = K_I(θ) e, K_P(θ) = GK(θ) K_P,0 + K_P,aero + θ K'_P,aero
  (likewise K_I), GK = 1/(1 + θ/K₁ + θ²/K₂) (3.113–3.118, D.69; the aerodynamic-damping terms
  are 0 in the thesis), limited to [θ_min, max_pitch] (θ_min = ``min_pitch``, or the
  minimum-pitch table below); then a pitch actuator, first order with time constant
  ``actuator_time_constant`` or second order (``actuator_order=2``: ``actuator_frequency``,
  ``actuator_damping``), and the rate limit ``max_pitch_rate``.

**Minimum pitch vs wind speed (region 1.5, optional).** With ``min_pitch_wind`` and
``min_pitch_table`` set, the lower pitch limit is θ_min(V_f), the table interpolated at V_f, a
first-order low-pass (time constant ``wind_filter_time``) of the measured wind speed
``Measurements.wind_speed`` (the simulator passes the free wind at the hub). This is the DTU
controller's minimum-pitch table (``theta_min`` > 90 in its htc init block: ``wptable.n`` of
⟨wind, θ_min⟩ against the hub wind filtered over 2 rotor periods at rated speed, constant 36) and
ROSCO's minimum-pitch schedule against its estimated wind speed. At the minimum rotor speed the
tip-speed ratio rises above the optimum as the wind falls, and pitching towards feather gives more
power and less thrust; :meth:`with_min_pitch_schedule` builds the table from the C_P-optimal pitch
at Ω_min (:func:`harpy_jax.control.tuning.min_pitch_schedule`). Without a table θ_min =
``min_pitch`` and the wind is not read. Every use of θ_min below (pitch limit, region weight, the
bumpless start) is θ_min(V_f).

**Switching without chatter — set-point smoothing** (the idea of ROSCO's set-point smoother): the
torque and pitch loops share the rated speed but each one's reference is moved away when the
*other* loop should be in charge, so the two integrators never fight over the same error:

    Ω_ref,Q = Ω_r − ΔΩ · ŝ(s_pitch),   s_pitch = σ((θ − θ_min − θ_sw) / w_θsw)
    Ω_ref,θ = Ω_r + ΔΩ · ŝ(s_torque),  s_torque = σ(((Q_hi − Q_G) / Q_r − q_sw) / w_q)

with σ the logistic function, ŝ(s) = (s − s₀)/(1 − s₀) the weight renormalised so that it is
exactly 0 at the switching variable's resting value (θ = θ_min; Q_G = Q_hi), θ the measured (or
actuator) pitch, Q_G the generator torque of the previous sample, Q_hi its upper limit and
ΔΩ = ``speed_shift``. Above rated (pitch well off its minimum) the torque loop's reference drops by
ΔΩ, its error stays positive and the torque sits on Q_hi; while the torque is below its upper
limit the pitch loop's reference rises by ΔΩ and the pitch sits on θ_min. Between, both blend
continuously. The pitch loop switches on the *torque margin* Q_hi − Q_G, not on the power deficit:
in region 3 the margin is constant (≈ 0) whatever Ω, so the switch adds no gain to the speed loop
(a power deficit P_r − Q_G n_g Ω would, at constant torque, feed Ω back through the sigmoid's
slope and raise the loop's frequency by several per cent), and its resting value gives no speed
bias: the steady state above rated is Ω_r exactly.

**Smoothness.** Every limit is a smooth saturation (:mod:`harpy_jax.control._smooth`): the torque
limits are rounded over ``torque_smoothing`` · Q_r, the pitch angle limits over ``pitch_smoothing``
[rad], the rate limit is ``r dt tanh(Δ/(r dt))``, the region weights are logistic. The integrators'
anti-windup is back-calculation towards the saturated output with time constant
``antiwindup_time``. So commands are C^∞ functions of the measurements, the state and the
parameters: gradients pass across region changes. The cost is a bias of at most
width · ln 2 at a corner (0.002 · Q_r of torque and 0.07° of pitch with the defaults).

**Actuator.** The pitch actuator is part of the controller state: ``Commands.pitch`` is the blade
pitch at the end of the sample (to be applied by the simulator), ``Commands.pitch_demand`` the
actuator's input. A simulator with its own actuator model uses ``pitch_demand`` and passes the
pitch it applies as ``Measurements.pitch``; with ``actuator_time_constant = 0`` and a large
``max_pitch_rate`` the controller's actuator is transparent.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import InputError
from ..turbine import Turbine
from . import tuning
from ._filters import low_pass_step
from ._smooth import sigmoid, smooth_clip, smooth_min, soft_limit
from .base import AbstractController, Commands, Measurements
from .drivetrain import equivalent_inertia, rotor_inertia as _rotor_inertia


class VariableSpeedPitchState(eqx.Module):
    """Memory of :class:`VariableSpeedPitchController`.

    Attributes:
        speed_filter: low-pass filter state [Ω_f (rad/s), dΩ_f/dt (rad/s²)].
        torque_min_integral: integrator of the minimum-speed torque PI [N m].
        torque_rated_integral: integrator of the rated-speed torque PI [N m].
        pitch_integral: integrator of the pitch PI, scheduled [rad].
        pitch: pitch-actuator output (blade pitch) [rad].
        generator_torque: the last generator torque commanded [N m] (for the power in the blend).
        pitch_rate: second-order actuator's rate state [rad/s].
        wind_speed_filtered: low-passed measured wind speed V_f for the minimum-pitch table [m/s]
            (0 and unused without a table).
    """

    speed_filter: Float[Array, " 2"]
    torque_min_integral: Float[Array, ""]
    torque_rated_integral: Float[Array, ""]
    pitch_integral: Float[Array, ""]
    pitch: Float[Array, ""]
    generator_torque: Float[Array, ""]
    pitch_rate: Float[Array, ""] = 0.0
    wind_speed_filtered: Float[Array, ""] = 0.0


def _f(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


class VariableSpeedPitchController(AbstractController):
    """Variable-speed, gain-scheduled pitch controller (module docstring: the laws).

    Attributes (SI; speeds on the low-speed shaft, torques on the generator shaft):
        rated_power: rated electrical power P_G,r [W].
        rated_rotor_speed: Ω_r [rad/s].
        min_rotor_speed: Ω_min [rad/s].
        gearbox_ratio: n_g [-]; efficiency: η [-].
        optimal_mode_gain: K of Q_G = K Ω² [N m/(rad/s)²].
        torque_kp, torque_ki: torque PI gains K_P^G [N m/(rad/s)], K_I^G [N m/rad].
        max_generator_torque: cap of the constant-power torque [N m].
        pitch_kp, pitch_ki: K_P,0 [rad/(rad/s)], K_I,0 [rad/rad].
        pitch_kp_aero, pitch_ki_aero: the parts of the pitch gains that take the aerodynamic
            damping −∂Q/∂Ω out of the loop (same units; 0 in the thesis), at θ = 0:
            K_P(θ) = GK(θ) K_P,0 + K_P,aero + θ K'_P,aero, likewise K_I (:meth:`from_design`).
        pitch_kp_aero_slope, pitch_ki_aero_slope: K'_P,aero, K'_I,aero, their slopes in θ
            [per rad] (0: unscheduled). The DTU controller schedules its aerodynamic-damping
            term on the pitch likewise (its constants 50–52).
        inv_k1, inv_k2: gain schedule 1/K₁ [1/rad], 1/K₂ [1/rad²].
        min_pitch, max_pitch: pitch limits [rad]; max_pitch_rate: [rad/s].
        min_pitch_wind, min_pitch_table: optional minimum-pitch schedule θ_min(V): wind speeds
            [m/s] (increasing) and pitch [rad], shape (m,); None: θ_min = ``min_pitch``.
        wind_filter_time: time constant of the wind-speed filter for the schedule [s] (default
            2 rotor periods at rated speed, 2 · 2π/Ω_r: the DTU controller's constant 36).
        actuator_time_constant: first-order pitch actuator [s] (0: none; ``actuator_order`` 1).
        actuator_frequency, actuator_damping: second-order pitch actuator θ̈ + 2 ζ_a ω_a θ̇ +
            ω_a² θ = ω_a² θ_d, ω_a = 2π ``actuator_frequency`` [Hz] (``actuator_order`` 2).
        filter_frequency: speed filter corner [Hz]; filter_damping: its ζ (order 2 only) [-].
        speed_shift: ΔΩ of the set-point smoothing [rad/s].
        switch_pitch, switch_pitch_width: θ_sw and w_θsw [rad].
        switch_torque, switch_torque_width: q_sw and w_q, fractions of rated torque [-].
        torque_smoothing: width of the torque limits, fraction of rated torque [-].
        pitch_smoothing: width of the pitch-angle limits [rad].
        antiwindup_time: back-calculation time constant [s].
        constant_power: region 3 at constant power (True) or constant torque (False) (static).
        filter_order: 1 or 2 (static).
        actuator_order: 1 or 2 (static).
    """

    rated_power: Float[Array, ""]
    rated_rotor_speed: Float[Array, ""]
    min_rotor_speed: Float[Array, ""]
    gearbox_ratio: Float[Array, ""]
    efficiency: Float[Array, ""]
    optimal_mode_gain: Float[Array, ""]
    torque_kp: Float[Array, ""]
    torque_ki: Float[Array, ""]
    max_generator_torque: Float[Array, ""]
    pitch_kp: Float[Array, ""]
    pitch_ki: Float[Array, ""]
    inv_k1: Float[Array, ""]
    inv_k2: Float[Array, ""]
    min_pitch: Float[Array, ""]
    max_pitch: Float[Array, ""]
    max_pitch_rate: Float[Array, ""]
    actuator_time_constant: Float[Array, ""] = 0.2
    actuator_frequency: Float[Array, ""] = 1.6
    actuator_damping: Float[Array, ""] = 0.8
    pitch_kp_aero: Float[Array, ""] = 0.0
    pitch_ki_aero: Float[Array, ""] = 0.0
    pitch_kp_aero_slope: Float[Array, ""] = 0.0
    pitch_ki_aero_slope: Float[Array, ""] = 0.0
    filter_frequency: Float[Array, ""] = 0.4
    filter_damping: Float[Array, ""] = 0.7
    speed_shift: Float[Array, ""] = None  # type: ignore[assignment]
    switch_pitch: Float[Array, ""] = math.radians(1.0)
    switch_pitch_width: Float[Array, ""] = math.radians(0.25)
    switch_torque: Float[Array, ""] = 0.01
    switch_torque_width: Float[Array, ""] = 0.0025
    torque_smoothing: Float[Array, ""] = 0.002
    pitch_smoothing: Float[Array, ""] = math.radians(0.1)
    antiwindup_time: Float[Array, ""] = 0.5
    min_pitch_wind: Float[Array, " m"] | None = None
    min_pitch_table: Float[Array, " m"] | None = None
    wind_filter_time: Float[Array, ""] = None  # type: ignore[assignment]
    constant_power: bool = eqx.field(static=True, default=False)
    filter_order: int = eqx.field(static=True, default=1)
    actuator_order: int = eqx.field(static=True, default=1)

    def __post_init__(self):
        if self.filter_order not in (1, 2):
            raise InputError(type(self).__name__, "filter_order", "1 or 2", self.filter_order)
        if self.actuator_order not in (1, 2):
            raise InputError(type(self).__name__, "actuator_order", "1 or 2", self.actuator_order)
        if self.speed_shift is None:  # 2 % of rated speed
            object.__setattr__(self, "speed_shift", 0.02 * self.rated_rotor_speed)
        if self.wind_filter_time is None:  # 2 rotor periods at rated speed (DTU constant 36)
            object.__setattr__(self, "wind_filter_time", 2.0 * 2.0 * math.pi / self.rated_rotor_speed)
        if (self.min_pitch_wind is None) != (self.min_pitch_table is None):
            raise InputError(type(self).__name__, "min_pitch_wind, min_pitch_table", "both given or both None",
                             (self.min_pitch_wind is None, self.min_pitch_table is None))
        if self.min_pitch_wind is not None and jnp.shape(self.min_pitch_wind) != jnp.shape(self.min_pitch_table):
            raise InputError(type(self).__name__, "min_pitch_table", f"shape {jnp.shape(self.min_pitch_wind)} "
                             "(that of min_pitch_wind)", jnp.shape(self.min_pitch_table))

    # ----------------------------------------------------------------------------------------
    @classmethod
    def from_turbine(
        cls,
        turbine: Turbine,
        *,
        tsr_opt=None,
        cp_opt=None,
        optimal_mode_gain=None,
        rotor_inertia=None,
        torque_frequency=0.05,
        torque_damping=0.7,
        air_density=tuning.RHO_AIR,
        **overrides,
    ) -> VariableSpeedPitchController:
        """Defaults from the turbine's :class:`~harpy_jax.ControllerData` and drivetrain.

        Pitch: K_P,0 = ``controller.kp``, K_I,0 = ``controller.ki``, K₁ = ``controller.kk`` with no
        quadratic term, limits and rate from ``controller`` (DTU 10 MW, WT_general_properties.xlsx:
        0–25°, 8°/s, KP 1.5, KI 0.64, KK 14°). Torque: K from ``tsr_opt`` and ``cp_opt`` (3.99;
        DTU 10 MW xlsx: 7.5 and 0.4679) unless ``optimal_mode_gain`` is given; the torque PI from
        :func:`~harpy_jax.control.tuning.torque_gains` at ``torque_frequency`` [Hz] and
        ``torque_damping`` (DTU's 0.05 Hz, 0.7) with I = I_R + n_g² I_G, I_R from
        :func:`~harpy_jax.control.drivetrain.rotor_inertia` unless ``rotor_inertia`` is given.
        Any field can be overridden by keyword.
        """
        c, d = turbine.controller, turbine.drivetrain
        if optimal_mode_gain is None:
            if tsr_opt is None or cp_opt is None:
                raise InputError(
                    f"turbine {turbine.name}", "tsr_opt, cp_opt", "both given (or optimal_mode_gain) for K of eq. 3.99",
                    (tsr_opt, cp_opt),
                )
            optimal_mode_gain = tuning.optimal_mode_gain(
                cp_opt, tsr_opt, turbine.rotor.tip_radius, d.efficiency, d.gearbox_ratio, air_density
            )
        i_r = _rotor_inertia(turbine) if rotor_inertia is None else rotor_inertia
        inertia = equivalent_inertia(i_r, d)
        tkp, tki = tuning.torque_gains(torque_frequency, torque_damping, inertia, d.efficiency, d.gearbox_ratio)
        rated_torque = c.rated_power / (d.gearbox_ratio * c.rated_rotor_speed)
        kw = dict(
            rated_power=c.rated_power,
            rated_rotor_speed=c.rated_rotor_speed,
            min_rotor_speed=c.min_rotor_speed,
            gearbox_ratio=d.gearbox_ratio,
            efficiency=d.efficiency,
            optimal_mode_gain=optimal_mode_gain,
            torque_kp=tkp,
            torque_ki=tki,
            max_generator_torque=1.5 * rated_torque,
            pitch_kp=c.kp,
            pitch_ki=c.ki,
            inv_k1=1.0 / c.kk,
            inv_k2=0.0 * c.kk,
            min_pitch=c.min_pitch,
            max_pitch=c.max_pitch,
            max_pitch_rate=c.max_pitch_rate,
        )
        kw.update(overrides)
        return cls(**kw)

    @classmethod
    def from_design(
        cls,
        torque: tuning.TorqueFn,
        *,
        rated_power,
        rated_rotor_speed,
        min_rotor_speed,
        rotor_radius,
        rotor_inertia,
        drivetrain,
        winds,
        min_pitch=0.0,
        max_pitch=math.radians(25.0),
        max_pitch_rate=math.radians(8.0),
        pitch_frequency=0.06,
        pitch_damping=0.7,
        torque_frequency=0.05,
        torque_damping=0.7,
        constant_power=False,
        quadratic_schedule=True,
        aero_damping=True,
        dt=None,
        design_wind=8.0,
        air_density=tuning.RHO_AIR,
        wake=None,
        min_fit_pitch=None,
        **overrides,
    ) -> VariableSpeedPitchController:
        """Tune every gain from the aerodynamics ``torque(V, Ω, θ)`` and a natural frequency and
        damping ratio per loop (appendix D) — the documented way to derive the defaults.

        * K (3.99) from λ_opt and C_P,opt of ``torque`` at ``design_wind`` and ``min_pitch``
          (:func:`~harpy_jax.control.tuning.optimal_tip_speed_ratio`);
        * the torque PI from :func:`~harpy_jax.control.tuning.torque_gains` (3.106–3.107);
        * the pitch schedule fitted from ``jax.grad`` of ``torque`` over pitch at rated speed and
          torque at ``winds`` (3.117, :func:`~harpy_jax.control.tuning.fit_gain_schedule`), and
          K_P,0, K_I,0 that place the pitch loop's poles at (``pitch_frequency``,
          ``pitch_damping``) with the generator's load slope (constant power) and the lags of
          the speed filter, the pitch actuator and half a sample (``dt``)
          (:func:`~harpy_jax.control.tuning.gains_from_poles`; without lags this is D.62, D.65);
        * with ``aero_damping``, the parts K_P,aero + θ K'_P,aero (likewise K_I) that remove the
          aerodynamic damping c_a = −∂Q/∂Ω from the loop. The gains are affine in c₀, so its
          share is −r(θ) times the gains per unit of c₀ at b = 1, r = (∂Q/∂Ω)/(∂Q/∂θ) along the
          operating line, here fitted as r₀ + r₁ θ over the above-rated samples (least squares).
          On the DTU 10 MW's steady BEM (frozen wake) r grows from 0.06 at 12 m/s to 0.33 at
          25 m/s, nearly linearly in θ: a constant share would over-compensate just above rated
          (too little damping) and under-compensate at high winds. The thesis neglects c_a
          ("normally small"); on a real rotor it grows with the wind and would over-damp the loop
          at high wind speeds.

        ``overrides`` sets any other field (filter, actuator, switching); they are applied before
        the lags are read, so the design sees the filter and actuator that the controller has.
        ``wake`` and ``min_fit_pitch`` go to :func:`~harpy_jax.control.tuning.fit_gain_schedule`
        (the wake of the derivatives the schedule and the gains are fitted from; see
        :meth:`tuned_for`).
        """
        eta, n_g = drivetrain.efficiency, drivetrain.gearbox_ratio
        inertia = equivalent_inertia(rotor_inertia, drivetrain)
        lam, cp = tuning.optimal_tip_speed_ratio(torque, rotor_radius, design_wind, min_pitch, air_density=air_density)
        k_opt = tuning.optimal_mode_gain(cp, lam, rotor_radius, eta, n_g, air_density)
        tkp, tki = tuning.torque_gains(torque_frequency, torque_damping, inertia, eta, n_g)
        rated_aero = rated_power / (eta * rated_rotor_speed)
        sched = tuning.fit_gain_schedule(
            torque, winds, rated_rotor_speed, rated_aero, min_pitch, max_pitch, quadratic=quadratic_schedule,
            min_fit_pitch=min_fit_pitch, wake=wake,
        )
        # aerodynamic damping: its share of the gains is −r(θ) · (the gains per unit of c₀ at
        # b = 1), r = (∂Q/∂Ω)/(∂Q/∂θ) along the operating line, fitted as r₀ + r₁ θ (weighted by
        # the above-rated samples)
        w = sched.above_rated
        ratio = jnp.where(w > 0, sched.dq_domega / jnp.where(w > 0, sched.dq_dtheta, 1.0), 0.0)
        design = jnp.stack([w, w * sched.pitch], axis=-1)
        r0, r1 = jnp.linalg.lstsq(design, w * ratio)[0]
        rated_torque = rated_power / (n_g * rated_rotor_speed)
        kw = dict(
            rated_power=rated_power, rated_rotor_speed=rated_rotor_speed, min_rotor_speed=min_rotor_speed,
            gearbox_ratio=n_g, efficiency=eta, optimal_mode_gain=k_opt, torque_kp=tkp, torque_ki=tki,
            max_generator_torque=1.5 * rated_torque, pitch_kp=0.0, pitch_ki=0.0,
            inv_k1=sched.inv_k1, inv_k2=sched.inv_k2, min_pitch=min_pitch, max_pitch=max_pitch,
            max_pitch_rate=max_pitch_rate, constant_power=constant_power,
        )
        kw.update(overrides)
        ctrl = cls(**kw)
        # a second-order filter counts as one lag with its low-frequency delay 2 ζ_f / ω_f
        lag_filter = (2.0 * ctrl.filter_damping if ctrl.filter_order == 2 else 1.0) / (2.0 * jnp.pi * ctrl.filter_frequency)
        lag_actuator = (
            ctrl.actuator_time_constant if ctrl.actuator_order == 1
            else 2.0 * ctrl.actuator_damping / (2.0 * jnp.pi * ctrl.actuator_frequency)
        )
        lags = [lag_actuator, lag_filter]
        if dt is not None:
            lags.append(0.5 * dt)
        load = tuning.generator_load_slope(rated_power, rated_rotor_speed, eta, constant_power)
        kp, ki = tuning.gains_from_poles(pitch_frequency, pitch_damping, inertia, sched.dq_dtheta_0, load, tuple(lags))
        kp_c, ki_c = tuning.gains_from_poles(pitch_frequency, pitch_damping, 0.0, 1.0, 1.0, tuple(lags))
        on = 1.0 if aero_damping else 0.0
        new = dict(pitch_kp=kp, pitch_ki=ki, pitch_kp_aero=-on * r0 * kp_c, pitch_ki_aero=-on * r0 * ki_c,
                   pitch_kp_aero_slope=-on * r1 * kp_c, pitch_ki_aero_slope=-on * r1 * ki_c)
        return ctrl.replace(**{k: v for k, v in new.items() if k not in overrides})

    @classmethod
    def tuned_for(cls, turbine: Turbine, torque: tuning.TorqueFn, *, winds=None, rotor_inertia=None,
                  wake="frozen", **design) -> VariableSpeedPitchController:
        """:meth:`from_design` with the turbine's ratings, limits, drivetrain and inertia.

        ``torque(V, Ω, θ, wake=...)`` is the steady aerodynamic torque of the turbine (the
        project's steady BEM, :func:`~harpy_jax.control.tuning.steady_torque`); ``winds`` default
        to 1 m/s steps from 11 to 25 m/s.

        ``wake`` (default ``"frozen"``) is the wake of the derivatives ∂Q/∂θ, ∂Q/∂Ω that the gain
        schedule and the pitch gains are fitted from (:func:`~harpy_jax.control.tuning.fit_gain_schedule`),
        as HAWCStab2 gives them and the DTU controller's KK1, KK2 were fitted from. The pitch loop
        (0.06 Hz) is fast against the dynamic inflow (Øye's time constants ≈ 8 s at rated), so the
        rotor responds with the frozen-wake gain; the equilibrium-wake gain vanishes at fine pitch
        (the schedule's K₁ comes out ≈ 0.6° instead of ≈ 12°), and a controller tuned on it has
        ≈ 10 times the design gain just above rated: a pitch limit cycle after a step to 12 m/s
        (experiment 004). ``wake=None`` differentiates ``torque`` as given (a torque function without
        the keyword, e.g. an analytic C_P surface that has no wake).
        """
        c = turbine.controller
        i_r = _rotor_inertia(turbine) if rotor_inertia is None else rotor_inertia
        winds = jnp.arange(11.0, 25.5, 1.0) if winds is None else winds
        kw = dict(min_pitch=c.min_pitch, max_pitch=c.max_pitch, max_pitch_rate=c.max_pitch_rate, wake=wake)
        kw.update(design)
        return cls.from_design(
            torque, rated_power=c.rated_power, rated_rotor_speed=c.rated_rotor_speed,
            min_rotor_speed=c.min_rotor_speed, rotor_radius=turbine.rotor.tip_radius, rotor_inertia=i_r,
            drivetrain=turbine.drivetrain, winds=winds, **kw,
        )

    def replace(self, **changes) -> VariableSpeedPitchController:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    # ----------------------------------------------------------------------------------------
    @property
    def rated_torque(self):
        """Rated generator torque P_G,r / (n_g Ω_r) [N m]."""
        return self.rated_power / (self.gearbox_ratio * self.rated_rotor_speed)

    @property
    def has_min_pitch_schedule(self) -> bool:
        """Whether the lower pitch limit follows a table against the filtered wind speed."""
        return self.min_pitch_table is not None

    def min_pitch_at(self, wind_speed):
        """θ_min(V) [rad]: the minimum-pitch table at ``wind_speed`` [m/s] (held beyond its ends),
        or ``min_pitch`` without a table."""
        if self.min_pitch_table is None:
            return self.min_pitch + 0.0 * jnp.asarray(wind_speed if wind_speed is not None else 0.0)
        return jnp.interp(wind_speed, self.min_pitch_wind, self.min_pitch_table)

    def with_min_pitch_schedule(self, torque: tuning.TorqueFn, winds=None) -> VariableSpeedPitchController:
        """A copy with the minimum-pitch table of the C_P-optimal pitch at the minimum rotor speed.

        At each wind of ``winds`` (default 3 to 12 m/s in 0.5 m/s steps) where the rotor runs at
        Ω_min — the steady aerodynamic torque ``torque(V, Ω_min, θ*)`` is below the K Ω_min² of
        the generator (n_g K Ω_min²/η), so the minimum-speed PI holds Ω_min — the table is θ*,
        the pitch that maximises the power at Ω_min
        (:func:`~harpy_jax.control.tuning.min_pitch_schedule`); elsewhere ``min_pitch``.
        HAWCStab2's ``.opt`` and the DTU controller's ``wptable`` are built the same way; ROSCO
        does it on its C_P surface.
        """
        winds = jnp.arange(3.0, 12.01, 0.5) if winds is None else jnp.asarray(winds)
        th = tuning.min_pitch_schedule(torque, winds, self.min_rotor_speed, self.min_pitch, self.max_pitch)
        q = jax.vmap(torque, in_axes=(0, None, 0))(winds, self.min_rotor_speed, th)
        q_gen = self.gearbox_ratio * self.optimal_mode_gain * self.min_rotor_speed**2 / self.efficiency
        table = jnp.where(q < q_gen, jnp.maximum(th, self.min_pitch), self.min_pitch + 0.0 * th)
        return self.replace(min_pitch_wind=winds, min_pitch_table=table)

    def _pitch_kp(self, gk, pitch):
        return gk * self.pitch_kp + self.pitch_kp_aero + pitch * self.pitch_kp_aero_slope

    def _pitch_ki(self, gk, pitch):
        return gk * self.pitch_ki + self.pitch_ki_aero + pitch * self.pitch_ki_aero_slope

    def _upper_torque(self, omega_f):
        if self.constant_power:
            w = self.torque_smoothing * self.rated_torque
            return smooth_min(self.rated_power / (self.gearbox_ratio * omega_f), self.max_generator_torque, w)
        return self.rated_torque + 0.0 * omega_f

    def _references(self, pitch, generator_torque, omega_f, th_min):
        def weight(x, offset, width):
            s0 = sigmoid(-offset / width)
            return (sigmoid((x - offset) / width) - s0) / (1.0 - s0)

        s_pitch = weight(pitch - th_min, self.switch_pitch, self.switch_pitch_width)
        margin = (self._upper_torque(omega_f) - generator_torque) / self.rated_torque
        s_torque = weight(margin, self.switch_torque, self.switch_torque_width)
        ref_torque = self.rated_rotor_speed - self.speed_shift * s_pitch
        ref_pitch = self.rated_rotor_speed + self.speed_shift * s_torque
        return ref_torque, ref_pitch

    def _laws(self, x1, x2, x3, pitch, q_prev, omega_f, th_min):
        """Unsaturated and saturated outputs of the three PI laws at the filtered speed."""
        w_q = self.torque_smoothing * self.rated_torque
        ref_q, ref_th = self._references(pitch, q_prev, omega_f, th_min)
        q_opt = self.optimal_mode_gain * omega_f**2
        q_hi = self._upper_torque(omega_f)
        e1 = omega_f - self.min_rotor_speed
        u1 = self.torque_kp * e1 + x1
        q1 = smooth_clip(u1, 0.0 * q_opt, q_opt, w_q)
        e2 = omega_f - ref_q
        u2 = self.torque_kp * e2 + x2
        q2 = smooth_clip(u2, q1, q_hi, w_q)
        gk = tuning.schedule_factor(pitch, self.inv_k1, self.inv_k2)
        e3 = omega_f - ref_th
        u3 = x3 + self._pitch_kp(gk, pitch) * e3
        th_d = smooth_clip(u3, th_min, self.max_pitch, self.pitch_smoothing)
        return (e1, u1, q1), (e2, u2, q2), (gk, e3, u3, th_d), (q_opt, q_hi)

    # ----------------------------------------------------------------------------------------
    def init(self, measurements: Measurements, generator_torque=None) -> VariableSpeedPitchState:
        """State for a turbine at ``measurements.rotor_speed`` and ``measurements.pitch``.

        Without ``generator_torque`` the turbine is taken to be in steady operation: rated torque
        where the pitch is off its minimum by more than ``switch_pitch``, else K Ω² limited to the
        rated torque. The integrators are set so that the first command continues it. With a
        minimum-pitch table the wind filter starts at ``measurements.wind_speed`` (required).
        """
        omega = _f(measurements.rotor_speed)
        v_f = self._measured_wind(measurements, 0.0 * omega)
        th_min = self.min_pitch_at(v_f) + 0.0 * omega
        pitch = th_min if measurements.pitch is None else _f(measurements.pitch)
        w_q = self.torque_smoothing * self.rated_torque
        q_opt = self.optimal_mode_gain * omega**2
        q_hi = self._upper_torque(omega)
        if generator_torque is None:
            s = sigmoid((pitch - th_min - self.switch_pitch) / self.switch_pitch_width)
            q0 = s * q_hi + (1.0 - s) * jnp.minimum(q_opt, q_hi)
        else:
            q0 = _f(generator_torque)
        ref_q, ref_th = self._references(pitch, q0, omega, th_min)
        margin = 8.0 * w_q
        u1 = jnp.where(q0 < q_opt - margin, q0, q_opt + margin)
        u2 = jnp.where(q0 > q_hi - margin, q_hi + margin, jnp.where(q0 < q_opt + margin, 0.0 * q0, q0))
        th_margin = 8.0 * self.pitch_smoothing
        u3 = jnp.where(pitch > th_min + th_margin, pitch, th_min - th_margin)
        gk = tuning.schedule_factor(pitch, self.inv_k1, self.inv_k2)
        return VariableSpeedPitchState(
            speed_filter=jnp.stack([omega, 0.0 * omega]),
            torque_min_integral=u1 - self.torque_kp * (omega - self.min_rotor_speed),
            torque_rated_integral=u2 - self.torque_kp * (omega - ref_q),
            pitch_integral=u3 - self._pitch_kp(gk, pitch) * (omega - ref_th),
            pitch=pitch,
            generator_torque=q0,
            pitch_rate=0.0 * pitch,
            wind_speed_filtered=v_f,
        )

    def _measured_wind(self, measurements: Measurements, default):
        """The measured wind speed; required with a minimum-pitch table."""
        if measurements.wind_speed is None:
            if self.has_min_pitch_schedule:
                raise InputError(type(self).__name__, "Measurements.wind_speed",
                                 "a wind-speed measurement (the controller has a minimum-pitch table)", None)
            return default
        return _f(measurements.wind_speed)

    def update(self, state: VariableSpeedPitchState, measurements: Measurements, dt):
        """One sample of length ``dt`` [s]; returns ``(Commands, VariableSpeedPitchState)``."""
        dt = _f(dt)
        z, omega_f = low_pass_step(
            state.speed_filter, _f(measurements.rotor_speed), dt,
            self.filter_frequency, self.filter_damping, self.filter_order,
        )
        pitch_meas = state.pitch if measurements.pitch is None else _f(measurements.pitch)
        v_meas = self._measured_wind(measurements, state.wind_speed_filtered)
        v_f = state.wind_speed_filtered + (1.0 - jnp.exp(-dt / self.wind_filter_time)) * (
            v_meas - state.wind_speed_filtered)
        (e1, u1, q1), (e2, u2, q2), (gk, e3, u3, th_d), _ = self._laws(
            state.torque_min_integral, state.torque_rated_integral, state.pitch_integral,
            pitch_meas, state.generator_torque, omega_f, self.min_pitch_at(v_f),
        )
        relax = 1.0 - jnp.exp(-dt / self.antiwindup_time)
        x1 = state.torque_min_integral + dt * self.torque_ki * e1 + relax * (q1 - u1)
        x2 = state.torque_rated_integral + dt * self.torque_ki * e2 + relax * (q2 - u2)
        x3 = state.pitch_integral + dt * self._pitch_ki(gk, pitch_meas) * e3 + relax * (th_d - u3)
        # actuator, exact for a held demand, then the smooth rate limit
        if self.actuator_order == 1:
            step = (1.0 - jnp.exp(-dt / self.actuator_time_constant)) * (th_d - state.pitch)
            rate = 0.0 * step
        else:
            za, _ = low_pass_step(
                jnp.stack([state.pitch, state.pitch_rate]), th_d, dt,
                self.actuator_frequency, self.actuator_damping, 2,
            )
            step, rate = za[0] - state.pitch, soft_limit(za[1], self.max_pitch_rate)
        step = soft_limit(step, self.max_pitch_rate * dt)
        pitch = state.pitch + step
        commands = Commands(
            generator_torque=q2, pitch=pitch, pitch_demand=th_d, pitch_rate=step / dt,
            rotor_speed_filtered=omega_f,
        )
        new = VariableSpeedPitchState(
            speed_filter=z, torque_min_integral=x1, torque_rated_integral=x2,
            pitch_integral=x3, pitch=pitch, generator_torque=q2, pitch_rate=rate, wind_speed_filtered=v_f,
        )
        return commands, new
