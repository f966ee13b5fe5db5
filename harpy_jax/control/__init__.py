"""Turbine control: controllers shaped like optax transformations, their tuning, the drivetrain.

* :class:`AbstractController` — ``init(measurements) -> state``,
  ``update(state, measurements, dt) -> (commands, state)``; parameters in the module, all memory
  in the state.
* :class:`VariableSpeedPitchController` — K Ω² below rated, PI torque at minimum and rated speed,
  gain-scheduled PI pitch above rated, set-point smoothing between regions, speed filter, pitch
  actuator (thesis §3.11, appendix D).
* :mod:`~harpy_jax.control.tuning` — K (3.99), gains from a natural frequency and damping ratio
  (appendix D), the gain schedule fitted from ``jax.grad`` of the steady torque (3.117).
* :mod:`~harpy_jax.control.drivetrain` — the drivetrain balance (3.101, D.16), rotor inertia.
* :mod:`~harpy_jax.control.analytic_rotor` — a rigid rotor with an analytic C_P surface.
* :class:`FreeRotor` (:mod:`~harpy_jax.control.loop`) — the adapter a simulator calls to close the
  loop: a sampled controller and the free rotor's drivetrain rates.
"""

from . import drivetrain, tuning
from .analytic_rotor import AnalyticRotor, simulate
from .base import AbstractController, Commands, Measurements
from .drivetrain import rotor_acceleration, rotor_inertia
from .loop import FreeRotor, FreeRotorState
from .tuning import (
    GainSchedule,
    fit_gain_schedule,
    gains_from_frequency,
    min_pitch_schedule,
    natural_frequency_from_gains,
    optimal_mode_gain,
    optimal_tip_speed_ratio,
    pitch_gains,
    steady_pitch,
    torque_gains,
)
from .variable_speed_pitch import VariableSpeedPitchController, VariableSpeedPitchState

__all__ = [
    "AbstractController",
    "AnalyticRotor",
    "Commands",
    "FreeRotor",
    "FreeRotorState",
    "GainSchedule",
    "Measurements",
    "VariableSpeedPitchController",
    "VariableSpeedPitchState",
    "drivetrain",
    "fit_gain_schedule",
    "gains_from_frequency",
    "min_pitch_schedule",
    "natural_frequency_from_gains",
    "optimal_mode_gain",
    "optimal_tip_speed_ratio",
    "pitch_gains",
    "rotor_acceleration",
    "rotor_inertia",
    "simulate",
    "steady_pitch",
    "torque_gains",
    "tuning",
]
