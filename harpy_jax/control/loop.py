"""The adapter a simulator calls to close the loop: a free rotor driven by a controller.

The simulator keeps its own structural and aerodynamic states and integrator; this module gives it
the two things it needs from the control side, as pure functions it can put in its ``lax.scan``:

1. **a sampled controller** (zero-order hold): at the start of every step of length ``dt`` the
   simulator calls :meth:`FreeRotor.sample` with the measured rotor speed (and the pitch it
   applied); the returned :class:`~harpy_jax.control.Commands` — generator torque and blade
   pitch — are held over the step;
2. **the drivetrain rates** for its integrator inside the step: :meth:`FreeRotor.rates` returns
   dψ/dt = Ω and dΩ/dt = (Q − n_g Q_G/η)/(I_R + n_g² I_G) (thesis 3.101, D.16), from the
   aerodynamic shaft torque Q that the simulator computes at its current state. The structural
   equations receive Ω and Ω̇ = ``rates(...)[1]`` (the generated equations take both as inputs).

Usage inside a simulator's step (sketch)::

    loop = FreeRotor.from_turbine(turbine, controller)
    lstate = loop.init(time=0.0, rotor_speed=omega0, pitch=theta0)
    def step(carry, t):
        x, lstate = carry
        cmd, lstate = loop.sample(lstate, t, dt)           # torque and pitch held over the step
        def f(t, y):                                       # y = (structure..., azimuth, Ω)
            q_aero = aero_shaft_torque(y, pitch=cmd.pitch)  # the simulator's own aerodynamics
            d_psi, d_omega = loop.rates(y.rotor_speed, q_aero, cmd.generator_torque)
            ...  # structural rates with Ω = y.rotor_speed, Ω̇ = d_omega
        x = integrate(f, x, t, t + dt)
        lstate = loop.measured(lstate, x.rotor_speed)      # what the next sample reads
        return (x, lstate), out

The rotor's inertia is the blades' (∫ m r² ds of the st table) plus the hub's
(:func:`~harpy_jax.control.drivetrain.rotor_inertia`). If the simulator's blades are flexible it
should pass the *rigid* rotor inertia here and let the structural equations carry the blades'
elastic coupling; if it keeps a shaft-torsion degree of freedom, use
:func:`~harpy_jax.control.drivetrain.two_mass_rates` instead of :meth:`FreeRotor.rates` and feed the
controller the generator speed divided by n_g.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..turbine import Drivetrain, Turbine
from .base import AbstractController, Commands, Measurements
from .drivetrain import rotor_acceleration, rotor_inertia as _rotor_inertia


class FreeRotorState(eqx.Module):
    """What the loop carries between samples.

    Attributes:
        controller: the controller's own state.
        rotor_speed: the last measured rotor speed [rad/s] (read by the next sample).
        pitch: the pitch the simulator applied over the last step [rad].
        wind_speed: the last measured wind speed [m/s] (the free wind at the hub), or None where
            the loop was started without one (the controller then gets no wind measurement).
    """

    controller: eqx.Module
    rotor_speed: Float[Array, ""]
    pitch: Float[Array, ""]
    wind_speed: Float[Array, ""] | None = None


class FreeRotor(eqx.Module):
    """A controller and the drivetrain balance it closes the loop through.

    Attributes:
        controller: any :class:`~harpy_jax.control.AbstractController`.
        rotor_inertia: I_R, blades and hub about the shaft [kg m²].
        drivetrain: gearbox ratio, generator inertia and efficiency.
    """

    controller: AbstractController
    rotor_inertia: Float[Array, ""]
    drivetrain: Drivetrain

    @classmethod
    def from_turbine(cls, turbine: Turbine, controller: AbstractController, rotor_inertia=None) -> FreeRotor:
        """I_R from the turbine's blades and hub unless ``rotor_inertia`` is given."""
        i_r = _rotor_inertia(turbine) if rotor_inertia is None else jnp.asarray(rotor_inertia)
        return cls(controller, i_r, turbine.drivetrain)

    def init(self, time, rotor_speed, pitch, generator_torque=None, wind_speed=None) -> FreeRotorState:
        """Loop state for a turbine at ``rotor_speed`` [rad/s] and ``pitch`` [rad] (bumpless start);
        ``wind_speed`` [m/s]: the measured wind at the start (None: the loop measures none)."""
        dtype = jnp.result_type(float)
        v = None if wind_speed is None else jnp.asarray(wind_speed, dtype)
        m = Measurements(
            time=jnp.asarray(time, dtype), rotor_speed=jnp.asarray(rotor_speed, dtype), pitch=jnp.asarray(pitch, dtype),
            wind_speed=v,
        )
        return FreeRotorState(self.controller.init(m, generator_torque), m.rotor_speed, m.pitch, v)

    def sample(self, state: FreeRotorState, time, dt) -> tuple[Commands, FreeRotorState]:
        """One controller sample at the start of a step: the commands to hold over ``dt``."""
        m = Measurements(time=jnp.asarray(time, state.rotor_speed.dtype), rotor_speed=state.rotor_speed, pitch=state.pitch,
                         wind_speed=state.wind_speed)
        cmd, cstate = self.controller.update(state.controller, m, dt)
        return cmd, FreeRotorState(cstate, state.rotor_speed, cmd.pitch, state.wind_speed)

    def measured(self, state: FreeRotorState, rotor_speed, pitch=None, wind_speed=None) -> FreeRotorState:
        """Record the rotor speed (and, with its own actuator, the pitch; and the wind speed where
        the loop measures one) at the end of a step."""
        if state.wind_speed is None or wind_speed is None:
            v = state.wind_speed
        else:
            v = jnp.asarray(wind_speed, state.wind_speed.dtype)
        return FreeRotorState(
            state.controller, jnp.asarray(rotor_speed, state.rotor_speed.dtype), state.pitch if pitch is None else pitch, v
        )

    def rates(self, rotor_speed, aero_torque, generator_torque):
        """``(dψ/dt, dΩ/dt)`` of the rigid drivetrain (3.101, D.16) [rad/s, rad/s²]."""
        return rotor_speed, rotor_acceleration(aero_torque, generator_torque, self.rotor_inertia, self.drivetrain)

    def equivalent_inertia(self):
        """I_R + n_g² I_G [kg m²]."""
        return self.rotor_inertia + self.drivetrain.gearbox_ratio**2 * self.drivetrain.generator_inertia
