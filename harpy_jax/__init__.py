"""harpy-jax: a differentiable, batched aeroelastic simulator for horizontal-axis wind turbines.

Quick start::

    import harpy_jax as hj
    turbine = hj.load_turbine("dtu_10mw")
"""

from ._xla import apply_defaults as _apply_xla_defaults

_apply_xla_defaults()  # before anything below can start JAX's backend

from ._errors import InputError  # noqa: E402
from .io.turbine_format import load_turbine
from .sim import Case, read_case, simulate, thesis_case  # noqa: F401  (the simulator)
from .turbine import (
    BladeStructure,
    ControllerData,
    Drivetrain,
    NacelleTower,
    Planform,
    Polars,
    Rotor,
    Tower,
    Turbine,
)

__version__ = "0.1.0"

__all__ = [
    "BladeStructure",
    "ControllerData",
    "Drivetrain",
    "InputError",
    "NacelleTower",
    "Planform",
    "Polars",
    "Rotor",
    "Tower",
    "Turbine",
    "__version__",
    "load_turbine",
]
