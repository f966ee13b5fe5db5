"""Implicit Newmark-β time step for stiff structures (issue 4: "Newmark-β as an option for stiff
cases"), beside the explicit RK4 of :func:`harpy_jax.sim.model.step`.

**The scheme.** Over a step of length h the structural coordinates follow Newmark's family::

    q_{n+1} = q_n + h q̇_n + h² [(½ − β) q̈_n + β q̈_{n+1}]
    q̇_{n+1} = q̇_n + h [(1 − γ) q̈_n + γ q̈_{n+1}]

with q̈_n the generalised acceleration of the equations of motion at the start of the step and
q̈_{n+1} the unknown, fixed by the equations of motion at the end of the step,
q̈_{n+1} = A(q_{n+1}, q̇_{n+1}, aerodynamic states_{n+1}, t_{n+1}), A being the simulator's own
right-hand side (:func:`harpy_jax.sim.model.rates`: M⁻¹ (F − C q̇ − K q) of the generated
equations, with the aerodynamic generalised forces of the sections at that state). β = ¼, γ = ½
(the default) is the average-acceleration (trapezoidal) rule: second order, unconditionally
stable, no numerical damping — a linear undamped oscillator keeps its energy exactly and its period
is lengthened by ΔT/T ≈ (ω h)²/12. γ > ½ damps the high frequencies (first order);
β = (γ + ½)²/4 is the choice of maximal high-frequency dissipation (:meth:`Newmark.damped`).

**The first-order states** — azimuth ψ, the dynamic-inflow and dynamic-stall states and, for a free
rotor, Ω — are advanced over the same step by the trapezoidal rule
y_{n+1} = y_n + h/2 [g(X_n) + g(X_{n+1})], with g evaluated at the same end-of-step iterate X_{n+1}
as the structural residual. The trapezoidal rule is what average-acceleration Newmark *is* on the
first-order form (q, q̇), so with the default β, γ the whole state is advanced by one consistent,
second-order, A-stable scheme; with γ > ½ the structure is first order and the aerodynamic states
stay second order.

**The solve.** The end-of-step unknowns z = (q̈_{n+1}, y_{n+1}) solve R(z) = 0,
R = (q̈ − A(X(z)), y − y_n − h/2 [g_n + g(X(z))]). A fixed number of iterations
(``Newmark.n_iter``, no convergence test, so that the step is differentiable by ``jax.grad``
through plain ``lax.fori_loop`` with static bounds — no ``while_loop``) of a modified Newton method
starting from the predictor z₀ = (q̈_n, y_n + h g_n) (for the stiff DOFs, ω h > 2, the
constant-velocity predictor q = q_n + h q̇_n instead of a held q̈_n):

* the structural block ∂R_q̈/∂q̈ = I − β h² ∂A/∂q − γ h ∂A/∂q̇ is the Jacobian at the start of
  the step, by forward mode (``jax.linearize`` of the right-hand side, applied to n_dof
  tangents, i.e. ``jacfwd``) — so it includes the
  dependence of the aerodynamic generalised forces on q and q̇ (aerodynamic stiffness and
  damping) and the stiff springs' h² β K_ii;
* the first-order block is approximated by its diagonal, found with the same linearisation
  applied to one tangent per *colour* (each state leaf, and each of the three velocity components
  of a leaf of frame-3 velocities); sections interact only weakly (through the skew angle, or the
  fixed grid's interpolation), so the sum over a colour is close to the diagonal. Only its
  damping part is used (1 − h/2 min(∂g_i/∂y_i, 0) ≥ 1), so the preconditioner never amplifies;
  it is there for the stiff first-order lags (the quasi-steady inflow's τ = 0.01 s at
  h = 0.02 s: h/2τ = 1, where a plain fixed-point iteration would not contract);
* the blocks' coupling (aerodynamic states ↔ structure) is left to the iteration (block Jacobi).

The Jacobian is taken once per step, at the start state (where the right-hand side is
evaluated anyway for the outputs and q̈_n, g_n: one linearisation gives both), factored, and
reused by the ``n_iter`` corrections (each one evaluation of the right-hand side at the
iterate). Converged, the step is the exact Newmark/trapezoidal step; with the fixed ``n_iter``
(default 4) the remaining iteration error on case 2.0 is ≈ 1e-10 of the power (≈ 30 × smaller
per correction; ``benchmarks/results/README.md``).

The outputs of a step are those of the start of the step, as with RK4. The free rotor's
controller is sampled once per step (zero-order hold) exactly as in RK4.

**Stiff DOFs.** With Newmark the DOFs whose frequency is too high for an explicit step need not be
locked (``Case.lock_stiff_dofs = False``, :func:`harpy_jax.sim.structure.flexible_kinematics`
with ``max_omega_dt = inf``): the DTU 10 MW's tower-top tilt spring (1e17 N m/rad; √(K/M) ≈
3.2e4 rad/s, ≈ 6.4e4 rad/s coupled) then moves, aliased but bounded, where RK4 would need
h < 2.8/ω ≈ 4e-5 s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree


@dataclass(frozen=True)
class Newmark:
    """Options of the implicit Newmark-β step (hashable: a static field of
    :class:`~harpy_jax.sim.model.SimModel`).

    Attributes:
        beta: β [-] (¼: average acceleration).
        gamma: γ [-] (½: no numerical damping; > ½ damps the high frequencies).
        n_iter: number of modified-Newton corrections per step (fixed; differentiable).
    """

    beta: float = 0.25
    gamma: float = 0.5
    n_iter: int = 4

    def __post_init__(self):
        if not (isinstance(self.n_iter, int) and self.n_iter >= 1):
            raise ValueError(f"Newmark.n_iter: expected an integer >= 1, got {self.n_iter!r}")
        if not (math.isfinite(self.gamma) and self.gamma >= 0.5):
            raise ValueError(f"Newmark.gamma: expected a number >= 0.5 (unconditional stability), got {self.gamma!r}")
        if not (math.isfinite(self.beta) and 0.5 * self.gamma <= self.beta <= 1.0):
            raise ValueError(f"Newmark.beta: expected gamma/2 <= beta <= 1 (unconditional stability), got "
                             f"{self.beta!r} with gamma = {self.gamma!r}")

    @classmethod
    def damped(cls, gamma: float, n_iter: int = 4) -> "Newmark":
        """γ > ½ with β = (γ + ½)²/4: unconditionally stable, maximal high-frequency damping."""
        return cls(beta=0.25 * (gamma + 0.5) ** 2, gamma=gamma, n_iter=n_iter)


def newmark_update(scheme: Newmark, h, q, qd, qdd, qdd_new):
    """(q_{n+1}, q̇_{n+1}) from the start values and the end acceleration (Newmark's formulas)."""
    b, g = scheme.beta, scheme.gamma
    q_new = q + h * qd + (h * h) * ((0.5 - b) * qdd + b * qdd_new)
    qd_new = qd + h * ((1.0 - g) * qdd + g * qdd_new)
    return q_new, qd_new


def _colours(tree) -> tuple[np.ndarray, int]:
    """A colour per element of ``ravel_pytree(tree)`` (static): one per leaf, three for a leaf
    whose last axis has length 3 (vector components)."""
    cols, base = [], 0
    for leaf in jax.tree_util.tree_leaves(tree):
        shape = np.shape(leaf)
        if len(shape) >= 1 and shape[-1] == 3:
            cols.append(base + np.broadcast_to(np.arange(3), shape).ravel())
            base += 3
        else:
            cols.append(np.full(int(np.prod(shape, dtype=np.int64)), base))
            base += 1
    if not cols:
        return np.zeros((0,), np.int64), 0
    return np.concatenate(cols).astype(np.int64), base


def solve(scheme: Newmark, h, q, qd, y, f_start, f_end, colours=None):
    """One Newmark step of the structure (q, q̇) together with the trapezoidal step of the
    first-order states ``y`` (a flat vector).

    Args:
        f_start: ``(q, q̇, y) -> ((q̈, g), aux)`` at the start of the step (g: the rates of ``y``;
            ``aux``: anything to return, e.g. the outputs). Linearised there once: its Jacobian
            is the modified-Newton matrix of the whole step.
        f_end: ``(q, q̇, y) -> (q̈, g)`` at the end of the step.
        colours: (colour array, n_colours) for ``y`` (:func:`_colours`); default one colour.

    Returns:
        (q_{n+1}, q̇_{n+1}, q̈_{n+1}, y_{n+1}, aux).
    """
    n = q.shape[0]
    m = y.shape[0]
    if colours is None:
        colours = (np.zeros((m,), np.int64), 1 if m else 0)
    col, n_col = colours
    dtype = jnp.result_type(q, y)
    b, gm = scheme.beta, scheme.gamma
    (qdd, g), lin, aux = jax.linearize(f_start, q, qd, y, has_aux=True)
    # Tangents of (q, q̇, y): ∂q_{n+1}/∂q̈_{n+1} = β h², ∂q̇_{n+1}/∂q̈_{n+1} = γ h for the n
    # structural unknowns, then one tangent per colour of the first-order states.
    eye = jnp.eye(n, dtype=dtype)
    mask = jnp.asarray(col[None, :] == np.arange(n_col)[:, None], dtype)  # (n_col, m)
    tq = jnp.concatenate([(b * h * h) * eye, jnp.zeros((n_col, n), dtype)])
    tqd = jnp.concatenate([(gm * h) * eye, jnp.zeros((n_col, n), dtype)])
    ty = jnp.concatenate([jnp.zeros((n, m), dtype), mask])
    d_a, d_g = jax.vmap(lin)(tq, tqd, ty)  # (n + n_col, n), (n + n_col, m)
    if n:
        lu = jax.scipy.linalg.lu_factor(eye - d_a[:n].T)  # ∂R_q̈/∂q̈ = I − ∂A/∂q̈
    if m:
        # ∂R_y/∂y on the diagonal ≈ 1 − h/2 ∂g/∂y (colour sums); only its damping part.
        diag = jnp.maximum(1.0 - 0.5 * h * jnp.sum(mask * d_g[n:], axis=0), 1.0)

    def residual(z):
        a1, y1 = z[:n], z[n:]
        q1, qd1 = newmark_update(scheme, h, q, qd, qdd, a1)
        a_eq, g1 = f_end(q1, qd1, y1)
        return jnp.concatenate([a1 - a_eq, y1 - y - 0.5 * h * (g + g1)])

    def correct(_, z):
        r = residual(z)
        parts = []
        if n:
            parts.append(z[:n] - jax.scipy.linalg.lu_solve(lu, r[:n]))
        if m:
            parts.append(z[n:] - r[n:] / diag)
        return jnp.concatenate(parts)

    # Predictor: q̈ held for the soft DOFs; for the stiff ones (β h² |∂A_i/∂q_i| > 1, i.e.
    # ω h > 2) the constant-velocity predictor q = q_n + h q̇_n, because there q̈_n ≈ ω² (q_n − q_eq)
    # would put q off by (ω h)² times the scheme's own oscillation (and into the equations'
    # nonlinear range for a 1e17 N m/rad spring). First-order states by Euler.
    stiff = jnp.abs(jnp.diagonal(d_a[:n])) > 1.0
    a_pred = jnp.where(stiff, -((0.5 - b) / b) * qdd, qdd)
    z0 = jnp.concatenate([a_pred, y + h * g]).astype(dtype)
    z = jax.lax.fori_loop(0, scheme.n_iter, correct, z0)
    a1, y1 = z[:n], z[n:]
    q1, qd1 = newmark_update(scheme, h, q, qd, qdd, a1)
    return q1, qd1, a1, y1, aux


def _first_order(state):
    """The first-order leaves of a SimState (or of its rates) as a tuple pytree."""
    return (state.azimuth, state.inflow, state.stall, state.rotor_speed)


def step(model, state, op):
    """One implicit Newmark-β step of length ``model.dt`` (``model.integrator`` a :class:`Newmark`):
    ``(state, op) -> (state, (outputs, spanwise))``, the outputs at the start of the step, as
    :func:`harpy_jax.sim.model.step` (the blades' quasi-static elastic twist likewise held over
    the step and set from the loads at its start)."""
    from .model import SimState, _settle_torsion, rates, sample_controller

    scheme: Newmark = model.integrator
    dt = model.dt
    cmd, lstate, state = sample_controller(model, state, op)
    y0, unravel = ravel_pytree(_first_order(state))
    t1 = state.t + jnp.asarray(dt, state.t.dtype)

    def at(t):
        def f(q, qd, y):
            az, inflow, stall, omega = unravel(y)
            s = SimState(t=t, azimuth=az, inflow=inflow, stall=stall, q=q, qd=qd, rotor_speed=omega,
                         torsion=state.torsion)
            d, out, span = rates(model, s, op, cmd)
            return (d.qd, ravel_pytree(_first_order(d))[0]), (out, span)
        return f

    def f_end(q, qd, y):  # the derivative alone, without the output channels
        az, inflow, stall, omega = unravel(y)
        s = SimState(t=t1, azimuth=az, inflow=inflow, stall=stall, q=q, qd=qd, rotor_speed=omega,
                     torsion=state.torsion)
        d = rates(model, s, op, cmd, outputs=False)
        return d.qd, ravel_pytree(_first_order(d))[0]

    h = jnp.asarray(dt, y0.dtype)
    q1, qd1, _, y1, (out, span) = solve(scheme, h, state.q, state.qd, y0, at(state.t), f_end,
                                        _colours(_first_order(state)))
    az, inflow, stall, omega = unravel(y1)
    new = SimState(t=t1, azimuth=jnp.mod(az, 2.0 * jnp.pi), inflow=inflow, stall=stall, q=q1, qd=qd1,
                   rotor_speed=omega, torsion=state.torsion)
    if op.control is not None:
        new = dataclasses.replace(new, control=lstate)
    new, out = _settle_torsion(model, new, out)
    return new, (out, span)
