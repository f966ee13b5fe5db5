"""Dynamic inflow on a fixed polar grid in the rotor plane (the thesis's future work; how HAWC2
does it, Madsen et al. 2020, "Implementation of the blade element momentum model on a polar grid
and its aeroelastic load impact", Wind Energ. Sci. 5).

For the ``sim`` helper — the family's interface, with the blades' azimuths passed (the other
models accept the same keyword and ignore it, so the switch is one option, see
:func:`~harpy_jax.aero.inflow.make_dynamic_inflow`)::

    model = FixedGridInflow(n_az=36)                      # n_az is static (it fixes a shape)
    state = model.init_state(w_qs, azimuth=psi)           # w_qs (..., blade, sec, 3), psi (..., blade)
    d_state = model.rhs(state, w_qs, a, r, tip_radius, v0, azimuth=psi)  # a (..., blade, sec)
    w = model.induced(state, azimuth=psi)                 # (..., blade, sec, 3), at the blades

* ``state`` is an :class:`OyeInflowState` of shape ``(..., n_az, sec, 3)``: Øye's two filters
  (3.85–3.88, :class:`OyeDynamicInflow`) at ``n_az`` fixed azimuths ψ_j = 2π j / n_az and the
  blade's sections' radii — the grid does not rotate. ``r`` is ``(sec,)`` or ``(..., blade, sec)``
  (then projected onto the grid like ``a``).
* ``azimuth`` [rad] is each blade's azimuth in the rotor plane, measured the same way for every
  blade (any origin and sense, as long as ``ψ_j`` and the blades use the same), e.g. the thesis's
  ψ_b = θ + 2π b / B (``SectionKinematics.azimuth_b``). It need not be wrapped.
* The vectors ``w_qs`` and ``W`` are in each blade's azimuth-following frame (the thesis's frame
  3: axial, in-plane tangential and radial components, the same frame the blade-following model
  is fed with): grid point j holds the components in the frame a blade at ψ_j would have, as
  HAWC2's grid holds axial and tangential induction. In this frame an axisymmetric induction is
  the same on every blade and at every grid point, so the projections keep it exactly. (Do not
  pass components in a non-rotating frame: a uniform tangential induction would then vary with
  azimuth and be smeared by the projection.)
* Each step, the blades' quasi-steady ``w_qs`` and induction ``a`` are projected onto the grid
  (``projection``) and the grid filters are advanced; the blades see the grid's ``W``
  interpolated linearly (periodically) in azimuth at their current positions.

Projections from the blades to the grid (static field ``projection``):

* ``"linear"``: each grid point takes the linear interpolation in azimuth between the two blades
  around it (any number of blades, any spacing). Averaged over a blade passage this is a
  triangular kernel of half-width 2π/B in azimuth: a harmonic n ψ of ``w_qs`` reaches the grid
  with the factor sinc²(n π / B) (0.684 for 1P and 3 blades), in phase.
* ``"trig"``: trigonometric interpolation through the B blades (Dirichlet kernel); the blades must
  be equally spaced. Exact for the mean and harmonics up to (B − 1)/2 (1P with 3 blades), so the
  grid sees a shear's or yaw's 1P induction pattern undamped.

Properties (tested in ``tests/test_unsteady_fixed_grid.py``):

* Uniform load (the same ``w_qs`` and ``a`` on every blade, at any time): every grid point sees
  the blades' value, so the blades get exactly the blade-following model's ``W``.
* Conservation while the blades sweep the cells: with equally spaced blades and ``n_az`` a
  multiple of B (linear; any ``n_az`` > B/2 for trig) every blade feeds the grid with the same
  total weight n_az / B at every instant, so the grid's azimuthal mean of ``W`` is exactly the
  blade-following filter of the blades' mean ``w_qs`` — whatever each blade carries.
* In a steady, axisymmetric state ``init_state`` is an exact rest point; with an azimuthal
  pattern the initial grid is the projection of the blades' values, which settles in a few τ1.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..._errors import InputError
from .base import AbstractDynamicInflow
from .oye import OyeDynamicInflow

_TWO_PI = 2.0 * jnp.pi


def _wrap(x):
    """x mod 2π in [0, 2π) (gradient 1)."""
    return jnp.mod(x, _TWO_PI)


class FixedGridInflow(AbstractDynamicInflow):
    """Øye's dynamic inflow on ``n_az`` fixed azimuths × sections, interpolated to the blades.

    Attributes:
        n_az: number of grid azimuths (static).
        oye: the per-grid-point filters (:class:`OyeDynamicInflow`, k = 0.6).
        projection: ``"linear"`` or ``"trig"``, how blade values reach the grid (static).
    """

    n_az: int = eqx.field(static=True, default=36)
    oye: OyeDynamicInflow = OyeDynamicInflow()
    projection: str = eqx.field(static=True, default="linear")

    def __check_init__(self):
        if self.projection not in ("linear", "trig"):
            raise InputError("FixedGridInflow", "projection", "'linear' or 'trig'", self.projection)
        if not isinstance(self.n_az, int) or self.n_az < 2:
            raise InputError("FixedGridInflow", "n_az", "an integer of at least 2", self.n_az)

    @property
    def grid_azimuth(self):
        """The grid's azimuths ψ_j = 2π j / n_az [rad], shape (n_az,)."""
        return _TWO_PI * jnp.arange(self.n_az) / self.n_az

    # ---- interpolation weights ------------------------------------------------------------
    def blade_to_grid_weights(self, azimuth):
        """Weights ``M (..., n_az, blade)``: grid value_j = Σ_b M_jb · blade value_b."""
        azimuth = jnp.asarray(azimuth, dtype=jnp.result_type(float))
        n_blade = azimuth.shape[-1]
        # x_jb = (ψ_j − ψ_b) mod 2π: how far grid point j is ahead of blade b.
        grid = jnp.reshape(self.grid_azimuth, (1,) * (azimuth.ndim - 1) + (self.n_az, 1))
        x = _wrap(grid - azimuth[..., None, :])
        if self.projection == "linear":
            behind = jnp.argmin(x, axis=-1)  # the last blade to have passed the grid point
            ahead = jnp.argmax(x, axis=-1)  # the next blade to come
            d_behind = jnp.min(x, axis=-1)
            d_ahead = _TWO_PI - jnp.max(x, axis=-1)
            span = d_behind + d_ahead  # the gap between the two blades, > 0 (2π for one blade)
            oh_b = jax.nn.one_hot(behind, n_blade, dtype=x.dtype)
            oh_a = jax.nn.one_hot(ahead, n_blade, dtype=x.dtype)
            return oh_b * (d_ahead / span)[..., None] + oh_a * (d_behind / span)[..., None]
        # Trigonometric interpolation through B equally spaced samples: the Dirichlet kernel
        # sin(Bx/2) / (B sin(x/2)) (odd B) or sin(Bx/2) / (B tan(x/2)) (even B), 2π-periodic,
        # evaluated at x centred in [−π, π) so that near a blade both sines are small numbers of
        # full relative precision; at x = 0 (a blade on the grid point) its limit, by the
        # double-where trick.
        half = 0.5 * (_wrap(x + jnp.pi) - jnp.pi)
        s = jnp.sin(half)
        on = jnp.abs(s) < 1e-9
        s_safe = jnp.where(on, 1.0, s)
        num = jnp.sin(n_blade * half)
        if n_blade % 2 == 1:
            regular = num / (n_blade * s_safe)
            limit = jnp.cos(n_blade * half) / jnp.cos(half)
        else:
            regular = num * jnp.cos(half) / (n_blade * s_safe)
            limit = jnp.cos(n_blade * half)
        return jnp.where(on, limit, regular)

    def grid_to_blade_weights(self, azimuth):
        """Weights ``P (..., blade, n_az)``: blade value_b = Σ_j P_bj · grid value_j (periodic
        linear interpolation on the uniform grid)."""
        azimuth = jnp.asarray(azimuth, dtype=jnp.result_type(float))
        s = _wrap(azimuth) * (self.n_az / _TWO_PI)
        i0 = jnp.floor(s)
        frac = s - i0
        i0 = i0.astype(jnp.int32) % self.n_az
        i1 = (i0 + 1) % self.n_az
        return (jax.nn.one_hot(i0, self.n_az, dtype=frac.dtype) * (1.0 - frac)[..., None]
                + jax.nn.one_hot(i1, self.n_az, dtype=frac.dtype) * frac[..., None])

    def to_grid(self, x_blade, azimuth):
        """Project per-blade values ``(..., blade, sec, 3)`` onto the grid ``(..., n_az, sec, 3)``."""
        return jnp.einsum("...jb,...bsc->...jsc", self.blade_to_grid_weights(azimuth), x_blade)

    def to_blades(self, x_grid, azimuth):
        """Interpolate grid values ``(..., n_az, sec, 3)`` to the blades ``(..., blade, sec, 3)``."""
        return jnp.einsum("...bj,...jsc->...bsc", self.grid_to_blade_weights(azimuth), x_grid)

    # ---- the family's interface (with azimuth) -------------------------------------------
    @staticmethod
    def _need(azimuth):
        if azimuth is None:
            raise InputError("FixedGridInflow", "azimuth", "the blades' azimuths (..., blade) [rad]", None)
        return jnp.asarray(azimuth, dtype=jnp.result_type(float))

    def init_state(self, w_qs, azimuth=None):
        azimuth = self._need(azimuth)
        return self.oye.init_state(self.to_grid(jnp.asarray(w_qs, dtype=azimuth.dtype), azimuth))

    def rhs(self, state, w_qs, a, r, tip_radius, v0, azimuth=None):
        azimuth = self._need(azimuth)
        w_qs = jnp.asarray(w_qs, dtype=azimuth.dtype)
        a = jnp.asarray(a, dtype=azimuth.dtype)
        w_grid = self.to_grid(w_qs, azimuth)
        a_grid = self.to_grid(a[..., None], azimuth)[..., 0]
        r = jnp.asarray(r, dtype=azimuth.dtype)
        if r.ndim >= 2:  # per blade: project the radii too
            r = self.to_grid(jnp.broadcast_to(r, a.shape)[..., None], azimuth)[..., 0]
        return self.oye.rhs(state, w_grid, a_grid, r, tip_radius, v0)

    def induced(self, state, azimuth=None):
        return self.to_blades(state.w, self._need(azimuth))
