"""Steady winds: uniform, and the power-law shear profile of thesis eq. 5.1."""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from .base import AbstractWind


def _direction(yaw: Float[Array, ""]) -> Float[Array, " 3"]:
    """Unit vector of the wind in frame 0 for a yaw misalignment ``yaw`` [rad].

    With yaw = 0 the wind blows along +y0 (downwind along the shaft). A positive yaw turns the
    wind direction about +z0 (which points down).
    """
    return jnp.stack([-jnp.sin(yaw), jnp.cos(yaw), jnp.zeros_like(yaw)])


class UniformWind(AbstractWind):
    """The same velocity everywhere and always.

    Attributes:
        speed: wind speed [m/s].
        yaw: direction of the wind relative to the rotor axis, rotation about z0 [rad].
    """

    speed: Float[Array, ""]
    yaw: Float[Array, ""] = 0.0

    def velocity(self, x0, t):
        u = self.speed * _direction(jnp.asarray(self.yaw, dtype=jnp.result_type(float)))
        return jnp.broadcast_to(u, x0.shape)

    def hub_speed(self, t):
        return jnp.asarray(self.speed)


class PowerLawShear(AbstractWind):
    """Power-law shear, thesis eq. 5.1: u(h) = u_ref (h / h_ref)^α.

    Attributes:
        speed: wind speed at the reference height [m/s].
        ref_height: reference height above ground (the hub height) [m].
        exponent: shear exponent α [-].
        yaw: wind direction relative to the rotor axis, about z0 [rad].
    """

    speed: Float[Array, ""]
    ref_height: Float[Array, ""]
    exponent: Float[Array, ""]
    yaw: Float[Array, ""] = 0.0

    def velocity(self, x0, t):
        height = -x0[..., 2]
        # Heights at or below the ground give zero wind (safe power for the gradient).
        above = height > 1e-3
        safe_h = jnp.where(above, height, self.ref_height)
        # (h/h_ref)^α as exp(α log(h/h_ref)): XLA:CPU's float64 pow is a scalar library call
        # (≈ 13 ns per point), exp and log vectorise (≈ 6 ns); equal to a few ulp
        factor = jnp.where(above, jnp.exp(self.exponent * jnp.log(safe_h / self.ref_height)), 0.0)
        u = self.speed * _direction(jnp.asarray(self.yaw, dtype=jnp.result_type(float)))
        return factor[..., None] * jnp.broadcast_to(u, x0.shape)

    def hub_speed(self, t):
        return jnp.asarray(self.speed)
