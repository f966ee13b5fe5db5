"""Wind fields: the inflow velocity at any point of frame 0 and time.

Frame 0 is the thesis's inertial frame (chapter 2): origin at the tower base, y downwind along the
un-yawed shaft (the rotor sits at −y from the tower top), z pointing *down* (the tower top is at
z = −h_t), x lateral, right-handed. Heights above ground are therefore ``-x0[..., 2]``.

:class:`TowerShadow` wraps any of them and adds the potential flow around the tower (its axis is
frame 0's z axis).
"""

from .base import AbstractWind
from .boxfile import BtsFile, WindBox, read_bts, read_hawc2_box, write_bts, write_hawc2_box
from .turbulent import TurbulentWind, ti_scale
from .tower_shadow import TowerShadow, potential_flow_disturbance
from .uniform import PowerLawShear, UniformWind

__all__ = [
    "AbstractWind", "BtsFile", "PowerLawShear", "TowerShadow", "TurbulentWind", "UniformWind", "WindBox",
    "potential_flow_disturbance", "read_bts", "read_hawc2_box", "ti_scale", "write_bts", "write_hawc2_box",
]
