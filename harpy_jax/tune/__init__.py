"""Gradient-based tuning of controllers and blades through the full simulation (issue 7).

* :mod:`~harpy_jax.tune.plant` — :class:`Plant` (model, controller, design factors), filter specs,
  :func:`realise`.
* :mod:`~harpy_jax.tune.loop` — the simulator's step in the tuning interface and the checkpointed time loop.
* :mod:`~harpy_jax.tune.gradient` — value and gradient by reverse or forward mode (``"auto"``:
  forward for a few scalar parameters).
* :mod:`~harpy_jax.tune.objective` — :class:`Cases`, the terms, :class:`ObjectiveSpec`,
  :func:`make_objective` (``objective(params, static, cases)``), :func:`pool_terms` (a set's terms
  from its cases' own).
* :mod:`~harpy_jax.tune.cases` — turbulent seeds and the appendix-D baseline controller.
* :mod:`~harpy_jax.tune.optimize` — the optax loop (:func:`~harpy_jax.tune.optimize.descend` on any
  objective, :func:`~harpy_jax.tune.optimize.tune` on a plant; minibatches, or SAG / SAGA over the
  training cases), held-out evaluation, log and plot;
  ``harpy tune TUNE.toml``.
"""

from .gradient import GRADIENT_MODES, resolve_mode
from .loop import CHECKPOINTS, LoopState, free_rotor_step, prescribed_step, run_reduced
from .objective import (
    TERMS,
    Cases,
    Constraint,
    ObjectiveSpec,
    evaluate_terms,
    make_objective,
    pool_terms,
    simulate_cases,
)
from .plant import Design, Plant, design_turbine, filter_spec, realise

__all__ = [
    "CHECKPOINTS", "GRADIENT_MODES", "Cases", "Constraint", "Design", "LoopState", "ObjectiveSpec", "Plant", "TERMS",
    "design_turbine", "free_rotor_step", "evaluate_terms", "filter_spec", "make_objective",
    "pool_terms", "prescribed_step", "realise", "resolve_mode", "run_reduced", "simulate_cases",
]
