"""The differentiable objective: terms from a batch of simulations, weights and constraints.

``objective(params, static, cases)`` — ``params`` is the part of a :class:`~harpy_jax.tune.plant.Plant`
an equinox filter spec picked out (``eqx.partition(plant, spec)``), ``static`` the rest; the two
are recombined with ``eqx.combine``, the plant is realised (:func:`~harpy_jax.tune.plant.realise`)
and every case of ``cases`` is simulated (``vmap`` over the cases, the time loop checkpointed as
:class:`Cases` says). The objective's *terms* (:data:`TERMS`) are computed from the reduced
channels after the spin-up:

=====================  ======  ==========================================================
term                   unit    definition (samples after the spin-up, pooled over the cases)
=====================  ======  ==========================================================
energy_J               J       Σ_cases ∫ P_el dt, P_el = Q_G n_g Ω (closed loop) or the
                               aerodynamic power (prescribed speed)
mean_power_W           W       mean of P_el
root_My_DEL_Nm         N m     1-Hz DEL (ranges, m = 10, N_ref = T_total · 1 Hz) of blade 1's
                               root M_y in the thesis's naming (table 58): the *flapwise*
                               structural root moment, channel ``root_mx`` (about x4;
                               aerodynamic + gravity + inertia, :mod:`harpy_jax.fatigue`)
tower_fa_DEL_Nm        N m     1-Hz DEL (m = 4) of the tower-base fore-aft moment of the
                               tower-top spring, k_ty · u_ty · H (u_ty the fore-aft, downwind
                               tower-top displacement; the structure's tower is a spring)
speed_penalty          -       mean ((Ω − Ω_r)/Ω_r)² (Ω_r the controller's rated speed)
mean_rotor_speed_rpm   rpm     mean of Ω
speed_std_rpm          rpm     standard deviation of Ω
overshoot              -       smooth max of (Ω − Ω_r)/Ω_r (log-sum-exp, sharpness 200)
max_rotor_speed_rpm    rpm     smooth max of Ω (the same)
peak_rotor_speed_rpm   rpm     the largest Ω itself (for reports; not smooth)
max_pitch_rate_deg_s   deg/s   smooth max of |dθ/dt| (log-sum-exp, sharpness 2 per deg/s)
max_tower_top_m        m       smooth max of |u_ty|
=====================  ======  ==========================================================

The fatigue terms count rainflow cycles of the *current* signals on the host inside the objective
(``jax.pure_callback`` on the signal with its gradient stopped; the cycle indices are integers) and
gather ranges in JAX, so the DEL's derivative is the one with the cycle identification held fixed
(:mod:`harpy_jax.fatigue`).

:class:`ObjectiveSpec` sets weights (and reference scales: each term is divided by its scale
before weighting) and constraints ``term ≥ bound`` or ``term ≤ bound``, enforced by a quadratic
penalty or an augmented Lagrangian (:meth:`ObjectiveSpec.update_multipliers` after each
iteration).

:func:`pool_terms` gives the terms of a set of cases from each case's own terms (all cases have the
same length and spin-up): sums and means as such, the pooled DELs as the power mean
(mean_i DEL_iᵐ)^(1/m) (the cycles are counted per case), the smooth maxima as the log-mean-exp of
the cases' smooth maxima, the standard deviation from the cases' means and deviations. It is
exact, and it is what the variance-reduced tuning loop (:mod:`~harpy_jax.tune.optimize`) keeps a
table of: the objective of the training set is a function of the per-case terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ..fatigue import Cycles, equivalent_load
from ..sim.model import Operation, Schedule, initial_state
from ..wind import AbstractWind
from .loop import LoopState, free_rotor_step, prescribed_step, run_reduced
from .plant import Plant, realise

# terms that are sums over the cases (the others are means, pooled DELs or maxima): a minibatch
# standing for more cases scales them up (``make_objective``'s ``extent``)
EXTENSIVE = ("energy_J",)
TERMS = ("energy_J", "mean_power_W", "root_My_DEL_Nm", "tower_fa_DEL_Nm", "speed_penalty", "mean_rotor_speed_rpm",
         "speed_std_rpm", "overshoot", "max_rotor_speed_rpm", "peak_rotor_speed_rpm", "max_pitch_rate_deg_s", "max_tower_top_m")
RPM = 30.0 / math.pi
# the DELs' Wöhler exponents and the smooth maxima's sharpness (max_rotor_speed_rpm's: 200 per
# rated speed in rpm, set in terms_of); pool_terms uses the same
DEL_EXPONENTS = {"root_My_DEL_Nm": 10.0, "tower_fa_DEL_Nm": 4.0}
SHARPNESS = {"overshoot": 200.0, "max_pitch_rate_deg_s": 2.0, "max_tower_top_m": 200.0}


class Cases(eqx.Module):
    """A batch of simulations (leading axis of ``wind``'s array leaves, ``rotor_speed``, ``pitch``).

    Attributes:
        wind: batched wind fields (e.g. a :class:`~harpy_jax.wind.TurbulentWind` whose box has a
            leading seed axis).
        rotor_speed: constant rotor speed [rad/s] (prescribed), or with ``closed_loop`` the
            reference speed of the plant (:func:`~harpy_jax.tune.plant.realise`) and the
            schedules' value, the run starting from the controller's operating point
            (:func:`harpy_jax.sim.model.initial_state`), (case,).
        pitch: constant pitch [rad] (prescribed; closed loop: the schedule's value), (case,).
        n_steps: steps per run (static).
        spinup_steps: steps left out of every term (static).
        closed_loop: controller and free rotor (the simulator's own, ``Operation.control``) or
            prescribed speed and pitch (static).
        checkpoint: "none", "segments" or "recursive" (static; :func:`~harpy_jax.tune.loop.run_reduced`).
        segment: steps per segment / number of checkpoints (static; None: ⌈√n⌉).
    """

    wind: AbstractWind
    rotor_speed: jax.Array
    pitch: jax.Array
    n_steps: int = eqx.field(static=True)
    spinup_steps: int = eqx.field(static=True, default=0)
    closed_loop: bool = eqx.field(static=True, default=True)
    checkpoint: str = eqx.field(static=True, default="segments")
    segment: int | None = eqx.field(static=True, default=None)

    @property
    def n_cases(self) -> int:
        return int(self.rotor_speed.shape[0])

    def take(self, idx) -> "Cases":
        """The cases at ``idx`` (host ints, or a (b,) integer JAX array inside a traced function)."""
        idx = idx if isinstance(idx, jax.Array) else np.asarray(idx)  # host ints, or a traced index array
        arrays, rest = eqx.partition(self, eqx.is_array)
        return eqx.combine(jax.tree_util.tree_map(lambda x: x[idx], arrays), rest)


def simulate_cases(plant: Plant, cases: Cases) -> dict:
    """Reduced channels (case, time, ...) of every case (spin-up included)."""
    arrays, rest = eqx.partition(cases, eqx.is_array)

    def one(arr):
        c = eqx.combine(arr, rest)
        model, loop = realise(plant, omega_ref=c.rotor_speed)
        dtype = jnp.result_type(model.turbine.planform.span)
        op0 = Operation(wind=c.wind, rotor_speed=Schedule.constant(c.rotor_speed, dtype),
                        pitch=Schedule.constant(c.pitch, dtype))
        if c.closed_loop:
            if loop is None:
                raise InputError("Plant", "controller", "a controller for a closed-loop case", None)
            op = Operation(wind=c.wind, rotor_speed=op0.rotor_speed, pitch=op0.pitch, control=loop)
            s0 = initial_state(model, op)
            state = LoopState(sim=s0, omega=s0.rotor_speed)
            step_fn = lambda s: free_rotor_step(model, op, s)  # noqa: E731
        else:
            s0 = initial_state(model, op0)
            state = LoopState(sim=s0, omega=jnp.asarray(c.rotor_speed, dtype))
            step_fn = lambda s: prescribed_step(model, op0, s)  # noqa: E731
        _, outs = run_reduced(step_fn, state, c.n_steps, checkpoint=c.checkpoint, segment=c.segment)
        return outs

    return jax.vmap(one)(arrays)


# ------------------------------------------------------------------------------------------------
def _rainflow_host(sig):
    """(…, nt) float → three (…, nt) arrays (i_start, i_end, count), padded with count 0."""
    import rainflow

    sig = np.asarray(sig, np.float64)
    nt = sig.shape[-1]
    flat = sig.reshape(-1, nt)
    i0 = np.zeros(flat.shape, np.int32)
    i1 = np.zeros(flat.shape, np.int32)
    cnt = np.zeros(flat.shape, sig.dtype)
    for r, s in enumerate(flat):
        cyc = list(rainflow.extract_cycles(s)) if np.all(np.isfinite(s)) else []
        n = min(len(cyc), nt)
        if n:
            _, _, c, a, b = (np.asarray(x) for x in zip(*cyc[:n]))
            i0[r, :n], i1[r, :n], cnt[r, :n] = a, b, c
    return i0.reshape(sig.shape), i1.reshape(sig.shape), cnt.reshape(sig.shape)


def current_cycles(signal) -> Cycles:
    """Rainflow cycles of ``signal`` (…, nt), counted on the host inside a traced function."""
    s = jax.lax.stop_gradient(signal)
    shapes = (jax.ShapeDtypeStruct(s.shape, jnp.int32), jax.ShapeDtypeStruct(s.shape, jnp.int32),
              jax.ShapeDtypeStruct(s.shape, s.dtype))
    i0, i1, cnt = jax.pure_callback(_rainflow_host, shapes, s, vmap_method="sequential")
    return Cycles(i0, i1, cnt)


def del_1hz_pooled(signal, m: float, dt: float):
    """1-Hz DEL of ``signal`` (case, nt) with the cycles of all cases pooled (N_ref = total time)."""
    n_ref = signal.shape[0] * signal.shape[1] * dt
    return equivalent_load(signal, current_cycles(signal), m, n_ref)


def smooth_max(x, sharpness):
    """Log-mean-exp (1/k) log mean exp(k x): smooth, between max(x) − log(n)/k and max(x)."""
    x = jnp.ravel(x)
    top = jax.lax.stop_gradient(jnp.max(x))
    return top + jnp.log(jnp.mean(jnp.exp(sharpness * (x - top)))) / sharpness


def _rated_speed(plant: Plant):
    if plant.controller is not None:
        return plant.controller.rated_rotor_speed
    return plant.model.turbine.controller.rated_rotor_speed


def terms_of(outs: dict, plant: Plant, cases: Cases) -> dict:
    """The objective's terms (:data:`TERMS`) from the reduced channels (module docstring)."""
    dt = plant.model.dt
    sl = slice(cases.spinup_steps, None)
    om = outs["rotor_speed"][:, sl]
    p_el = outs["electrical_power"][:, sl]
    # "blade-root M_y" (issue 7, thesis table 58) is the flapwise moment: our root_mx (about x4),
    # the structural moment with gravity and inertia (harpy_jax.sim.model.blade_root_moments).
    my = outs["root_mx"][:, sl, 0]
    uty = outs["tower_top_y"][:, sl]
    tb = plant.model.turbine
    m_tower = tb.nacelle.k_ty * uty * tb.rotor.tower_height
    om_r = _rated_speed(plant)
    rel = (om - om_r) / om_r
    # pitch rate from the applied pitch (held over each step): Δθ / dt
    rate = jnp.diff(outs["pitch"], axis=1)[:, max(cases.spinup_steps - 1, 0):] / dt * (180.0 / math.pi)
    mean_om = jnp.mean(om)
    return {
        "energy_J": jnp.sum(p_el) * dt,
        "mean_power_W": jnp.mean(p_el),
        "root_My_DEL_Nm": del_1hz_pooled(my, DEL_EXPONENTS["root_My_DEL_Nm"], dt),
        "tower_fa_DEL_Nm": del_1hz_pooled(m_tower, DEL_EXPONENTS["tower_fa_DEL_Nm"], dt),
        "speed_penalty": jnp.mean(rel**2),
        "mean_rotor_speed_rpm": mean_om * RPM,
        "speed_std_rpm": jnp.sqrt(jnp.mean((om - mean_om) ** 2)) * RPM,
        "overshoot": smooth_max(rel, SHARPNESS["overshoot"]),
        "max_rotor_speed_rpm": smooth_max(om * RPM, 200.0 / (om_r * RPM)),
        "peak_rotor_speed_rpm": jnp.max(om) * RPM,
        "max_pitch_rate_deg_s": smooth_max(jnp.sqrt(rate**2 + 1e-12), SHARPNESS["max_pitch_rate_deg_s"]),
        "max_tower_top_m": smooth_max(jnp.sqrt(uty**2 + 1e-12), SHARPNESS["max_tower_top_m"]),
    }


def _weighted_smooth_max(x, w, sharpness):
    """(1/k) log Σ wᵢ exp(k xᵢ) (Σ w = 1): the smooth max of pooled samples from the cases' own."""
    top = jax.lax.stop_gradient(jnp.max(jnp.where(w > 0, x, -jnp.inf)))
    return top + jnp.log(jnp.sum(w * jnp.exp(sharpness * jnp.where(w > 0, x - top, 0.0)))) / sharpness


def pool_terms(per_case: dict, mask, plant: Plant) -> dict:
    """The terms of a set of n cases from every case's own terms (module docstring).

    ``per_case``: term → (n,) values, each from :func:`terms_of` on one case (equal lengths and
    spin-up); ``mask`` (n,): 1 where the entry is known, 0 where not — the known cases stand for
    all n (means over them; the :data:`EXTENSIVE` sums × n / known). With every entry known the
    result equals the terms of the n cases simulated together (to rounding).
    """
    mask = jnp.asarray(mask)
    n = mask.shape[0]
    w = mask / jnp.sum(mask)
    known = mask > 0
    mean = lambda x: jnp.sum(w * jnp.where(known, x, 0.0))  # noqa: E731
    out = {}
    for k in EXTENSIVE:
        out[k] = n * mean(per_case[k])
    out["mean_power_W"] = mean(per_case["mean_power_W"])
    out["speed_penalty"] = mean(per_case["speed_penalty"])
    for k, m in DEL_EXPONENTS.items():
        d = per_case[k]
        top = jax.lax.stop_gradient(jnp.max(jnp.where(known, jnp.abs(d), 0.0)))
        top = jnp.where(top > 0, top, 1.0)
        out[k] = top * mean((d / top) ** m) ** (1.0 / m)
    om = mean(per_case["mean_rotor_speed_rpm"])
    out["mean_rotor_speed_rpm"] = om
    dev = jnp.where(known, per_case["mean_rotor_speed_rpm"] - om, 0.0)
    out["speed_std_rpm"] = jnp.sqrt(jnp.maximum(mean(per_case["speed_std_rpm"] ** 2 + dev**2), 1e-300))
    for k, s in SHARPNESS.items():
        out[k] = _weighted_smooth_max(per_case[k], w, s)
    out["max_rotor_speed_rpm"] = _weighted_smooth_max(per_case["max_rotor_speed_rpm"], w,
                                                      200.0 / (_rated_speed(plant) * RPM))
    out["peak_rotor_speed_rpm"] = jnp.max(jnp.where(known, per_case["peak_rotor_speed_rpm"], -jnp.inf))
    return {k: out[k] for k in TERMS}


def evaluate_terms(plant: Plant, cases: Cases) -> dict:
    """Simulate the cases and return the terms (jit/grad-friendly)."""
    return terms_of(simulate_cases(plant, cases), plant, cases)


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Constraint:
    """``term ≥ bound`` (sense "ge") or ``term ≤ bound`` ("le"); violation measured relative to |bound|."""

    term: str
    bound: float
    sense: str = "ge"

    def violation(self, value):
        """g(x) ≤ 0 when satisfied."""
        b = self.bound
        scale = abs(b) if b != 0 else 1.0
        return ((b - value) if self.sense == "ge" else (value - b)) / scale


@dataclass(frozen=True)
class ObjectiveSpec:
    """Weights, scales and constraints of an objective.

    Attributes:
        weights: term → weight (the objective is Σ w · term / scale).
        scales: term → reference value (default 1); typically the baseline's terms, so that the
            objective of the baseline is Σ w.
        constraints: :class:`Constraint` s.
        method: "penalty" (ρ/2 · max(0, g)²) or "augmented_lagrangian" (Powell–Hestenes–Rockafellar:
            (max(0, λ + ρ g)² − λ²)/(2ρ), λ updated by :meth:`update_multipliers`).
        rho: penalty parameter ρ.
    """

    weights: dict
    scales: dict = field(default_factory=dict)
    constraints: tuple = ()
    method: str = "penalty"
    rho: float = 1e4

    def __post_init__(self):
        for k in list(self.weights) + list(self.scales) + [c.term for c in self.constraints]:
            if k not in TERMS:
                raise InputError("ObjectiveSpec", k, f"one of {TERMS}", k)
        if self.method not in ("penalty", "augmented_lagrangian"):
            raise InputError("ObjectiveSpec", "method", "'penalty' or 'augmented_lagrangian'", self.method)

    def combine(self, terms: dict, multipliers=None):
        """(value, parts) from the terms: the weighted sum plus the constraint terms."""
        val = 0.0
        parts = {}
        for k, w in self.weights.items():
            parts[k] = w * terms[k] / self.scales.get(k, 1.0)
            val = val + parts[k]
        lam = multipliers if multipliers is not None else jnp.zeros((len(self.constraints),))
        for i, c in enumerate(self.constraints):
            g = c.violation(terms[c.term])
            if self.method == "penalty":
                pen = 0.5 * self.rho * jnp.maximum(g, 0.0) ** 2
            else:
                pen = (jnp.maximum(lam[i] + self.rho * g, 0.0) ** 2 - lam[i] ** 2) / (2.0 * self.rho)
            parts[f"constraint:{c.term}"] = pen
            val = val + pen
        return val, parts

    def initial_multipliers(self):
        return jnp.zeros((len(self.constraints),))

    def update_multipliers(self, multipliers, terms):
        """λ ← max(0, λ + ρ g) (augmented Lagrangian; unchanged for the penalty method)."""
        if self.method != "augmented_lagrangian":
            return multipliers
        g = jnp.stack([jnp.asarray(c.violation(terms[c.term])) for c in self.constraints])
        return jnp.maximum(multipliers + self.rho * g, 0.0)

    def objective_of(self, terms: dict, multipliers=None):
        """The objective's value without constraints' multipliers' updates (for reporting)."""
        return self.combine(terms, multipliers)[0]


def make_objective(spec: ObjectiveSpec):
    """``objective(params, static, cases, multipliers=None) -> (value, terms)``; jit/grad-friendly.

    ``params`` and ``static`` are the two halves of ``eqx.partition(plant, filter_spec)``.
    ``extent``: how many cases ``cases`` stands for over how many it holds (a minibatch of the
    training set: n_train / batch); the :data:`EXTENSIVE` terms (the energy, a sum over the cases)
    are multiplied by it, so that a bound set on the full set applies to the batch's terms.
    """

    def objective(params, static, cases: Cases, multipliers=None, extent=1.0):
        plant = eqx.combine(params, static)
        terms = evaluate_terms(plant, cases)
        terms = {k: v * extent if k in EXTENSIVE else v for k, v in terms.items()}
        val, parts = spec.combine(terms, multipliers)
        return val, {"terms": terms, "parts": parts}

    return objective
