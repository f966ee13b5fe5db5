"""Time loops for tuning: prescribed speed or closed loop, with checkpointing for reverse mode.

The simulator's own loop (:func:`harpy_jax.sim.simulate.run`) records every channel at every step
and, differentiated in reverse mode, keeps every step's residuals: memory grows with the run
(≈ 0.3 MB per step for the flexible DTU 10 MW, so 30 000 steps do not fit). This module wraps the
simulator's own step (:func:`harpy_jax.sim.model.step`) in a loop that keeps only what the
objective reads:

* :func:`free_rotor_step` — the simulator's own free-rotor step (``Operation.control``: the
  controller sampled once per step, Ω and ψ in the same RK4 step, the two-mass drivetrain when
  θ_sy is active), wrapped to this module's interface. (An earlier loop of this package with Ω̇
  lagged one step, ``engine = "lagged"``, duplicated it and is retired.)
* :func:`prescribed_step` — the simulator's own :func:`~harpy_jax.sim.model.step` (prescribed Ω
  and pitch schedules), wrapped to the same interface.
* :func:`run_reduced` — ``lax.scan`` of a step that keeps only the *reduced* channels the
  objective needs (a few scalars per step), with the time loop checkpointed by ``checkpoint``:

  - ``"none"``: plain scan (reverse mode stores every step);
  - ``"segments"``: a scan over segments of ``segment`` steps whose body — a scan of the steps —
    is ``jax.checkpoint``-ed: reverse mode stores the state at segment boundaries and recomputes
    one segment's steps at a time (memory ∝ n/segment + segment; segment ≈ √n is optimal);
  - ``"recursive"``: ``equinox.internal.scan(kind="checkpointed")`` — the binomial (treeverse)
    checkpointing that diffrax's ``RecursiveCheckpointAdjoint`` uses, with ``segment``
    checkpoints (memory ∝ checkpoints, recomputation ∝ log).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..sim.model import Operation, SimModel, SimState, step

CHECKPOINTS = ("none", "segments", "recursive")
CHECKPOINT_MODES = CHECKPOINTS


class LoopState(eqx.Module):
    """State of a tuning run.

    Attributes:
        sim: the simulator's state (time, azimuth, inflow, stall, q, q̇; for a free rotor also Ω
            and the controller's loop state).
        omega: rotor speed Ω [rad/s] after the step.
    """

    sim: SimState
    omega: Float[Array, ""]


def reduced_outputs(out: dict, extra: dict) -> dict:
    """The channels the objective terms read, per step (scalars or per blade)."""
    keep = ("rotor_speed", "pitch", "wind_speed", "aero_power", "thrust", "shaft_torque", "root_mx", "root_my",
            "tip_flap", "tip_edge", "tower_top_x", "tower_top_y")
    red = {k: out[k] for k in keep}
    red.update(extra)
    return red


def free_rotor_step(model: SimModel, op: Operation, state: LoopState):
    """The simulator's own free-rotor step (``op.control`` a FreeRotor: Ω and ψ in its RK4 step,
    exact Ω̇ in every stage, the two-mass drivetrain when θ_sy is active), in this interface."""
    s_new, (out, _) = step(model, state.sim, op)
    extra = {
        "generator_torque": out["generator_torque"],
        "electrical_power": out["electrical_power"],
        "pitch_rate": jnp.zeros_like(out["aero_power"]),  # not an output: taken from Δpitch in the terms
        "pitch_demand": out["pitch"],
    }
    return LoopState(sim=s_new, omega=s_new.rotor_speed), reduced_outputs(out, extra)


def prescribed_step(model: SimModel, op: Operation, state: LoopState):
    """The simulator's own step (prescribed Ω and pitch), in the same interface."""
    s_new, (out, _) = step(model, state.sim, op)
    extra = {
        "generator_torque": jnp.zeros_like(out["aero_power"]),
        "electrical_power": out["aero_power"],
        "pitch_rate": jnp.zeros_like(out["aero_power"]),
        "pitch_demand": out["pitch"],
    }
    om = op.rotor_speed(s_new.t)
    return LoopState(sim=s_new, omega=om), reduced_outputs(out, extra)


def run_reduced(step_fn, state: LoopState, n_steps: int, *, checkpoint: str = "segments",
                segment: int | None = None):
    """``n_steps`` of ``step_fn(state) -> (state, outputs)``; returns (state, outputs (n_steps, ...)).

    Args:
        checkpoint: "none", "segments" or "recursive" (module docstring). Static.
        segment: steps per checkpointed segment ("segments"; default ⌈√n⌉, n_steps must be a
            multiple — otherwise the remainder runs in a last, shorter segment) or the number of
            checkpoints ("recursive"; default ⌈√n⌉).
    """
    if checkpoint not in CHECKPOINTS:
        raise ValueError(f"checkpoint must be one of {CHECKPOINTS}, got {checkpoint!r}")
    body = lambda s, _: step_fn(s)  # noqa: E731
    if checkpoint == "none" or n_steps <= 1:
        return jax.lax.scan(body, state, None, length=n_steps)
    import math

    seg = segment or max(1, math.isqrt(n_steps - 1) + 1)
    if checkpoint == "recursive":
        import equinox.internal as eqxi

        return eqxi.scan(body, state, None, length=n_steps, kind="checkpointed", checkpoints=min(seg, n_steps))
    seg = min(seg, n_steps)
    n_seg, rest = divmod(n_steps, seg)

    @jax.checkpoint
    def segment_fn(s, _):
        return jax.lax.scan(body, s, None, length=seg)

    state, outs = jax.lax.scan(segment_fn, state, None, length=n_seg)
    outs = jax.tree_util.tree_map(lambda x: x.reshape((n_seg * seg,) + x.shape[2:]), outs)
    if rest:
        state, tail = jax.checkpoint(lambda s: jax.lax.scan(body, s, None, length=rest))(state)
        outs = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), outs, tail)
    return state, outs
