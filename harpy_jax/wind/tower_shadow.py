"""Tower shadow: the potential flow around the tower cylinder added to any wind.

The classical model (HAWC2 ``tower_shadow_method 1``, OpenFAST AeroDyn ``TwrPotent = 1``): each
horizontal slice of the tower is a 2-D cylinder of radius R(h) in a uniform stream. In the
tower's frame with x along the stream V and y across it, at a distance r = √(x² + y²) from the
tower axis,

    u = V [1 − R² (x² − y²) / r⁴],      v = −V 2 R² x y / r⁴.

The disturbance is linear in the stream, and written with the horizontal offset **r** from the
tower axis and the horizontal wind **V_h** it is a reflection that needs no wind direction:

    Δ**V_h** = (R² / r⁴) [r² **V_h** − 2 (**r**·**V_h**) **r**],

so it holds for any wind direction (yaw) and has no singularity where V_h → 0. The vertical
component is left as it is.

What is multiplied, and where (the choices, and why):

* **The local total wind.** **V_h** is the horizontal part of the wrapped wind's velocity at
  the section itself, turbulence included: AeroDyn scales its disturbance by the undisturbed
  wind at the nearest tower point (turbulence included; the OpenFAST AeroDyn theory manual,
  "Tower influence models", and its issue #837), Ashes by the wind at the blade station. The
  two differ only by the frozen turbulence between the section and the tower axis (the
  overhang, ≈ 1 s at 8 m/s), and the local value needs no second wind evaluation. With a
  steady wind it is the mean wind, as in the classical model.
* **Up- and downwind alike.** The potential flow is symmetric fore and aft, and is applied on
  both sides as AeroDyn's ``TwrPotent = 1`` does (no wake deficit behind the tower: that is
  HAWC2's jet model / AeroDyn's ``TwrShadow``, for downwind rotors, not built). The blades of an
  upwind rotor never pass behind the tower.
* **Inside the tower** (r ≤ R, a blade inside the tower, i.e. a failed simulation) the
  disturbance is zero, as AeroDyn suppresses it at the tower surface; the division is guarded
  by a double ``where`` so values and gradients stay finite at r → 0.
* **Beyond the ends** of the radius table (above the tower top, below its base) the disturbance
  fades out over one end radius with AeroDyn's cos² taper, cos²(π/2 · d/R_end) at a distance d
  past the end, zero beyond: continuous with a continuous slope. Between the stations R is
  interpolated linearly in height.
* **A straight, fixed tower.** The tower axis is frame 0's z axis (x0 = y0 = 0, the tower base
  at the origin, heights −z0); the tower-top displacement and tilt are ignored for the shadow
  (a fraction of a metre against the ≈ 18 m blade-tower clearance of the DTU 10 MW).

HAWC2's ``tower_shadow_method 3`` (``tower_shadow_potential_2``, the DTU 10 MW DLB master file's
choice) reads the same radius table; its manual's description of what differs from method 1
was not at hand, so this is the classical potential flow of method 1, with the table of
``tower_shadow_potential_2``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, Float

from .base import AbstractWind


def potential_flow_disturbance(
    x0: Float[Array, "... 3"],
    u0: Float[Array, "... 3"],
    height: Float[Array, " n"],
    radius: Float[Array, " n"],
) -> Float[Array, "... 3"]:
    """The tower's potential-flow disturbance Δu0 [m/s] (frame 0) at points ``x0`` [m] (frame 0)
    where the undisturbed wind is ``u0`` [m/s].

    ``height``, ``radius``: the tower radius R [m] at heights above the tower base [m] (strictly
    increasing, at least two stations), interpolated linearly; see the module docstring for the
    end taper and the inside of the tower. Differentiable everywhere (zero inside the tower).
    """
    h = -x0[..., 2]
    r_t = jnp.interp(h, height, radius)  # constant beyond the ends (the end radius)
    # Past an end: d / R_end in [0, 1) tapers the disturbance by cos²(π/2 · d/R_end).
    past = jnp.maximum(jnp.maximum(height[0] - h, h - height[-1]), 0.0)
    has_r = r_t > 0.0
    rel = past / jnp.where(has_r, r_t, 1.0)
    taper = jnp.where(rel < 1.0, jnp.cos(0.5 * math.pi * jnp.minimum(rel, 1.0)) ** 2, 0.0)
    rx, ry = x0[..., 0], x0[..., 1]
    r2 = rx * rx + ry * ry
    outside = r2 > r_t * r_t
    safe_r2 = jnp.where(outside, r2, 1.0)
    k = jnp.where(outside, taper * r_t * r_t / (safe_r2 * safe_r2), 0.0)  # R² / r⁴
    ux, uy = u0[..., 0], u0[..., 1]
    dot = rx * ux + ry * uy
    dux = k * (r2 * ux - 2.0 * rx * dot)
    duy = k * (r2 * uy - 2.0 * ry * dot)
    return jnp.stack([dux, duy, jnp.zeros_like(dux)], axis=-1)


class TowerShadow(AbstractWind):
    """A wind with the tower's potential-flow shadow added (module docstring).

    Attributes:
        wind: the undisturbed wind (any :class:`AbstractWind`; a turbulent box stays a pytree
            leaf, so ``vmap`` over boxes works as before).
        height: stations of the radius table, height above the tower base (frame 0: −z0) [m],
            strictly increasing, at least two.
        radius: tower radius at those heights [m] (zero: no shadow there).
    """

    wind: AbstractWind
    height: Float[Array, " n"]
    radius: Float[Array, " n"]

    def velocity(self, x0, t):
        u0 = self.wind.velocity(x0, t)
        return u0 + potential_flow_disturbance(x0, u0, self.height, self.radius).astype(u0.dtype)

    def hub_speed(self, t):
        return self.wind.hub_speed(t)
