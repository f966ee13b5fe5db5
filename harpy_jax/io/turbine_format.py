"""The harpy-jax turbine format: a folder with a commented datasheet and CSV tables.

A turbine folder holds

- ``turbine.toml``: the datasheet, one field a line, each with a comment giving its unit and
  meaning. Values are SI; angles are in the unit the key names (``tilt_deg``); the reader converts
  them to radians. Sections: ``[rotor]``, ``[nacelle]`` (masses, inertias and the thesis's §2.5
  tower-top and shaft springs), ``[drivetrain]``, ``[controller]``, ``[tables]`` (file names of the
  planform and structure tables, and optionally of the tower table) and one ``[[polars]]`` entry
  per airfoil polar table.
- CSV tables whose first row names each column and its unit, ``name [unit]``: the planform, the
  blade structure, the tower radius (optional, for the tower shadow) and one polar per relative
  thickness.

``turbines/README.md`` documents every field. Reading is in two steps, as the style guide asks:
:func:`read_turbine` parses and checks the folder into NumPy (:class:`TurbineData`, SI and
radians), :func:`build_turbine` makes the JAX :class:`~harpy_jax.turbine.Turbine`.
:func:`load_turbine` does both and finds the reference turbines shipped as package data.

Every problem raises :class:`harpy_jax.InputError` naming the file, the field and what was
expected: an unknown or missing key, a value of the wrong type, non-monotonic stations, a negative
mass or stiffness, a polar not covering −180°…180°, tables of mismatched length, a missing table
file, a non-numeric cell.
"""

from __future__ import annotations

import csv
import importlib.resources
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._errors import InputError

DATASHEET = "turbine.toml"
FORMAT_VERSION = 1


# --------------------------------------------------------------------------------------------------
# The schema: one place that says what each field is.
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Field:
    """One datasheet field.

    kind: "float", "int", "bool" or "str". unit: the unit the file uses. check: "positive",
    "nonnegative", "fraction" (0 < x <= 1), "any". to_si: factor from the file's unit to the
    model's (π/180 for degrees). meaning: one line for the README and error messages.
    """

    kind: str
    unit: str
    check: str
    meaning: str
    to_si: float = 1.0


DEG = math.pi / 180.0

TOP_LEVEL: dict[str, Field] = {
    "format_version": Field("int", "-", "positive", "turbine format version (this reader: 1)"),
    "name": Field("str", "-", "any", "turbine name"),
    "description": Field("str", "-", "any", "one line on what the turbine is and where it comes from"),
}

SECTIONS: dict[str, dict[str, Field]] = {
    "rotor": {
        "n_blades": Field("int", "-", "positive", "number of blades"),
        "hub_radius": Field("float", "m", "nonnegative", "blade root distance from the rotor axis, along the blade axis"),
        "tip_radius": Field("float", "m", "positive", "hub_radius + blade length along the blade axis (un-coned)"),
        "tilt_deg": Field("float", "deg", "any", "shaft tilt, positive nose up", DEG),
        "cone_deg": Field("float", "deg", "any", "blade cone, positive tips upwind (thesis θ_cone)", DEG),
        "overhang": Field("float", "m", "any", "horizontal distance from the tower axis to the rotor centre"),
        "shaft_length": Field("float", "m", "positive", "s_l: from the tower top O1 to the rotor centre O3 along the shaft"),
        "hub_height": Field("float", "m", "positive", "height of the rotor centre above the ground"),
        "tower_height": Field("float", "m", "positive", "h_t: height of the tower top O1 (start of the shaft) above the ground"),
        "clockwise": Field("bool", "-", "any", "true when the rotor turns clockwise seen from upwind"),
    },
    "nacelle": {
        "nacelle_mass": Field("float", "kg", "nonnegative", "nacelle mass"),
        "hub_mass": Field("float", "kg", "nonnegative", "hub mass"),
        "nacelle_inertia_tilt": Field("float", "kg m^2", "nonnegative", "nacelle inertia about the tilt (lateral, frame 1 x) axis"),
        "nacelle_inertia_yaw": Field("float", "kg m^2", "nonnegative", "nacelle inertia about the yaw (vertical, z) axis"),
        "nacelle_inertia_roll": Field("float", "kg m^2", "nonnegative", "nacelle inertia about the roll (fore-aft) axis"),
        "hub_inertia": Field("float", "kg m^2", "nonnegative", "hub inertia about the shaft axis"),
        "k_tx": Field("float", "N/m", "positive", "tower-top translational spring, fore-aft (thesis §2.5 k_t,x)"),
        "k_ty": Field("float", "N/m", "positive", "tower-top translational spring, side-side (k_t,y)"),
        "g_tx": Field("float", "N m/rad", "positive", "tower-top tilt rotational spring (G_t,x)"),
        "g_tz": Field("float", "N m/rad", "positive", "tower-top yaw torsional spring (G_t,z, eq. 2.49)"),
        "g_sy": Field("float", "N m/rad", "positive", "shaft torsional spring (G_s,y, eq. 2.48)"),
    },
    "drivetrain": {
        "gearbox_ratio": Field("float", "-", "positive", "generator speed / rotor speed"),
        "generator_inertia": Field("float", "kg m^2", "nonnegative", "generator inertia about its own (high-speed) shaft"),
        "efficiency": Field("float", "-", "fraction", "generator (electrical) efficiency, 0 < η <= 1"),
    },
    "controller": {
        "rated_power": Field("float", "W", "positive", "rated electrical power"),
        "rated_rotor_speed": Field("float", "rad/s", "positive", "rated rotor speed"),
        "min_rotor_speed": Field("float", "rad/s", "nonnegative", "minimum rotor speed"),
        "min_pitch_deg": Field("float", "deg", "any", "minimum pitch angle", DEG),
        "max_pitch_deg": Field("float", "deg", "any", "maximum pitch angle", DEG),
        "max_pitch_rate_deg_s": Field("float", "deg/s", "positive", "maximum pitch rate", DEG),
        "kp": Field("float", "rad/(rad/s)", "any", "proportional pitch gain K_P (thesis eq. 3.113)"),
        "ki": Field("float", "rad/rad", "any", "integral pitch gain K_I (thesis eq. 3.114)"),
        "kk_deg": Field("float", "deg", "positive", "gain-scheduling angle KK: the gain halves at pitch = KK", DEG),
    },
    "tables": {
        "planform": Field("str", "-", "any", "planform CSV file, relative to the folder"),
        "structure": Field("str", "-", "any", "blade structure CSV file, relative to the folder"),
        "tower": Field("str", "-", "any", "tower radius CSV file, relative to the folder (optional: for the tower shadow)"),
    },
}

# Keys a section may leave out.
OPTIONAL: dict[str, tuple[str, ...]] = {"tables": ("tower",)}

POLAR_ENTRY: dict[str, Field] = {
    "file": Field("str", "-", "any", "polar CSV file, relative to the folder"),
    "rel_thickness": Field("float", "-", "positive", "relative thickness t/c of the airfoil (0.241 for 24.1 %)"),
    "name": Field("str", "-", "any", "airfoil name"),
}

# Columns of each table: (name, unit, check, to_si, meaning).
PLANFORM_COLUMNS: tuple[tuple[str, str, str, float, str], ...] = (
    ("span", "m", "nonnegative", 1.0, "distance along the blade axis from the blade root"),
    ("chord", "m", "positive", 1.0, "chord"),
    ("twist", "deg", "any", DEG, "aerodynamic twist β, positive towards feather: α = φ − (θ_p + β) (thesis eq. 3.57)"),
    ("rel_thickness", "-", "positive", 1.0, "relative thickness t/c"),
    ("pitch_axis", "-", "any", 1.0, "chord fraction from the leading edge of the section's reference point"),
    ("prebend", "m", "any", 1.0, "reference point's offset along frame 4 y (flapwise, + downwind)"),
    ("sweep", "m", "any", 1.0, "reference point's offset along frame 4 x (edgewise)"),
)

STRUCTURE_COLUMNS: tuple[tuple[str, str, str, float, str], ...] = (
    ("span", "m", "nonnegative", 1.0, "station along the blade axis from the blade root"),
    ("mass", "kg/m", "nonnegative", 1.0, "mass per length"),
    ("ei_flap", "N m^2", "positive", 1.0, "flapwise bending stiffness E·I_x"),
    ("ei_edge", "N m^2", "positive", 1.0, "edgewise bending stiffness E·I_y"),
    ("gj", "N m^2", "positive", 1.0, "torsional stiffness G·I_p"),
    ("ea", "N", "positive", 1.0, "axial stiffness E·A"),
    ("structural_twist", "deg", "any", DEG, "principal bending axes from the chord frame (HAWC2 st 'pitch', right-handed about z)"),
    ("chord_twist", "deg", "any", DEG, "twist of the chord frame at the station, the planform's convention (towards feather)"),
    ("x_cg", "m", "any", 1.0, "centre of mass offset, chord frame x"),
    ("y_cg", "m", "any", 1.0, "centre of mass offset, chord frame y"),
    ("x_e", "m", "any", 1.0, "elastic centre offset, chord frame x"),
    ("y_e", "m", "any", 1.0, "elastic centre offset, chord frame y"),
    ("x_sh", "m", "any", 1.0, "shear centre offset, chord frame x"),
    ("y_sh", "m", "any", 1.0, "shear centre offset, chord frame y"),
    ("ri_x", "m", "nonnegative", 1.0, "radius of gyration about the chord frame x axis"),
    ("ri_y", "m", "nonnegative", 1.0, "radius of gyration about the chord frame y axis"),
    ("ga_x", "N", "positive", 1.0, "shear stiffness k_x·G·A along the principal x (edgewise) axis"),
    ("ga_y", "N", "positive", 1.0, "shear stiffness k_y·G·A along the principal y (flapwise) axis"),
)

TOWER_COLUMNS: tuple[tuple[str, str, str, float, str], ...] = (
    ("height", "m", "nonnegative", 1.0, "height above the tower base (the ground) along the tower axis"),
    ("radius", "m", "nonnegative", 1.0, "outer tower radius the wind sees (potential-flow tower shadow)"),
)

POLAR_COLUMNS: tuple[tuple[str, str, str, float, str], ...] = (
    ("alpha", "deg", "any", DEG, "angle of attack, −180…180, increasing"),
    ("cl", "-", "any", 1.0, "lift coefficient"),
    ("cd", "-", "any", 1.0, "drag coefficient"),
    ("cm", "-", "any", 1.0, "pitching moment coefficient (about the quarter chord)"),
)


def header(columns) -> list[str]:
    """The header row of a table: ``name [unit]`` for each column."""
    return [f"{name} [{unit}]" for name, unit, *_ in columns]


# --------------------------------------------------------------------------------------------------
# The NumPy side: what a folder holds, in SI and radians.
# --------------------------------------------------------------------------------------------------


@dataclass
class TurbineData:
    """A turbine folder parsed and checked, as NumPy (SI, radians).

    Attributes:
        path: the folder.
        name, description: from the datasheet.
        rotor, nacelle, drivetrain, controller: field name (without the ``_deg``/``_deg_s``
            suffix, converted to radians) -> value.
        planform, structure: column name -> 1-D array.
        tower: column name -> 1-D array of the tower table, or None (no ``[tables] tower``).
        polars: ``alpha`` (aoa,), ``rel_thickness`` (set,), ``cl``/``cd``/``cm`` (set, aoa) on the
            common α grid, sets ordered by thickness; ``names`` the airfoil names in that order.
    """

    path: Path
    name: str
    description: str
    rotor: dict
    nacelle: dict
    drivetrain: dict
    controller: dict
    planform: dict[str, np.ndarray]
    structure: dict[str, np.ndarray]
    polars: dict = field(default_factory=dict)
    tower: dict[str, np.ndarray] | None = None


def _si_key(key: str) -> str:
    for suffix in ("_deg_s", "_deg"):
        if key.endswith(suffix):
            return key[: -len(suffix)]
    return key


def _check_value(path: Path, where: str, f: Field, value):
    """Type- and range-check one datasheet value; return it in SI."""
    expected = f"{f.kind} [{f.unit}] ({f.meaning})"
    if f.kind == "str":
        if not isinstance(value, str):
            raise InputError(path, where, f"a string: {f.meaning}", value)
        if "file" in f.meaning and not value.strip():
            raise InputError(path, where, f"a file name: {f.meaning}", value)
        return value
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise InputError(path, where, f"true or false: {f.meaning}", value)
        return value
    if f.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(path, where, f"an integer: {expected}", value)
        if f.check == "positive" and value <= 0:
            raise InputError(path, where, f"a positive integer: {expected}", value)
        return value
    # float: integers are accepted (TOML writes 5 for 5.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(path, where, f"a number: {expected}", value)
    value = float(value)
    if not math.isfinite(value):
        raise InputError(path, where, f"a finite number: {expected}", value)
    if f.check == "positive" and not value > 0:
        raise InputError(path, where, f"a positive number: {expected}", value)
    if f.check == "nonnegative" and not value >= 0:
        raise InputError(path, where, f"a non-negative number: {expected}", value)
    if f.check == "fraction" and not 0 < value <= 1:
        raise InputError(path, where, f"a number in (0, 1]: {expected}", value)
    return value * f.to_si


def _check_keys(path: Path, where: str, table: dict, schema: dict[str, Field], optional=()):
    prefix = f"{where}." if where else ""
    for key in table:
        if key not in schema:
            raise InputError(
                path, f"{prefix}{key}", f"one of the known keys of {where or 'the top level'}: {', '.join(schema)}",
                "an unknown key",
            )
    for key in schema:
        if key not in table and key not in optional:
            raise InputError(path, f"{prefix}{key}", f"a value: {schema[key].kind} [{schema[key].unit}] ({schema[key].meaning})", "nothing (missing key)")


def read_table(path: Path, columns, label: str) -> dict[str, np.ndarray]:
    """Read one CSV table: a header row ``name [unit]`` per column, then rows of numbers.

    Columns may come in any order but must be exactly those of ``columns``, with their units.
    Returns column name -> array in SI (degrees converted to radians).
    """
    if not path.is_file():
        raise InputError(path, label, "a CSV table file (named in turbine.toml)", "no such file")
    with path.open(newline="") as fh:
        rows = [r for r in csv.reader(fh)]
    rows = [[c.strip() for c in r] for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(path, "header", f"a header row: {', '.join(header(columns))}", "an empty file")
    head = rows[0]
    known = {f"{name} [{unit}]": k for k, (name, unit, *_) in enumerate(columns)}
    by_name = {name: unit for name, unit, *_ in columns}
    order = []
    for h in head:
        if h not in known:
            name = h.split("[")[0].strip()
            if name in by_name:
                raise InputError(path, f"column '{name}'", f"the unit [{by_name[name]}]: header '{name} [{by_name[name]}]'", h)
            raise InputError(path, f"column '{h}'", f"one of the columns {', '.join(known)}", "an unknown column")
        if known[h] in order:
            raise InputError(path, f"column '{h}'", "each column once", "a repeated column")
        order.append(known[h])
    for k, (name, unit, *_) in enumerate(columns):
        if k not in order:
            raise InputError(path, f"column '{name} [{unit}]'", "a column of that name in the header row", "missing column")
    data = np.empty((len(rows) - 1, len(head)))
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise InputError(
                path, f"row {i}", f"{len(head)} cells, one per header column (all columns of equal length)", f"{len(r)} cells"
            )
        for j, cell in enumerate(r):
            try:
                v = float(cell)
            except ValueError:
                v = float("nan")
            if not math.isfinite(v):
                raise InputError(path, f"{head[j]} (row {i})", "a finite number", cell)
            data[i - 2, j] = v
    if data.shape[0] < 2:
        raise InputError(path, "rows", "at least 2 rows of numbers below the header", data.shape[0])
    out = {}
    for j, k in enumerate(order):
        name, unit, check, to_si, meaning = columns[k]
        col = data[:, j]
        where = f"{name} [{unit}]"
        bad = np.flatnonzero(col < 0) if check == "nonnegative" else np.flatnonzero(col <= 0) if check == "positive" else []
        if len(bad):
            kind = "non-negative" if check == "nonnegative" else "positive"
            raise InputError(path, f"{where} (row {bad[0] + 2})", f"{kind} values ({meaning})", float(col[bad[0]]))
        out[name] = col * to_si
    return out


def _check_increasing(path: Path, where: str, x: np.ndarray, what: str):
    bad = np.flatnonzero(np.diff(x) <= 0)
    if len(bad):
        raise InputError(path, f"{where} (row {bad[0] + 3})", f"strictly increasing {what}",
                         f"{x[bad[0]]:g} followed by {x[bad[0] + 1]:g}")


def _resolve(turbine: str | os.PathLike) -> Path:
    """A turbine folder from a built-in name or a user path."""
    p = Path(turbine)
    if p.is_file() and p.name == DATASHEET:
        return p.parent
    if p.is_dir():
        return p
    root = importlib.resources.files("harpy_jax.turbines")
    names = sorted(c.name for c in root.iterdir() if c.is_dir() and (c / DATASHEET).is_file())
    if isinstance(turbine, str) and turbine in names:
        return Path(str(root / turbine))
    raise InputError(
        turbine, "turbine", f"a turbine folder holding {DATASHEET}, or a built-in turbine: {', '.join(names)}",
        "no such folder",
    )


def read_turbine(turbine: str | os.PathLike) -> TurbineData:
    """Parse and check a turbine folder (or a built-in name) into NumPy, SI and radians."""
    folder = _resolve(turbine)
    sheet = folder / DATASHEET
    if not sheet.is_file():
        raise InputError(sheet, "file", f"the datasheet {DATASHEET} in the turbine folder", "no such file")
    try:
        doc = tomllib.loads(sheet.read_text())
    except tomllib.TOMLDecodeError as err:
        raise InputError(sheet, "syntax", "valid TOML", str(err)) from err

    top = {k: v for k, v in doc.items() if not isinstance(v, (dict, list))}
    for key, value in doc.items():
        if isinstance(value, (dict, list)) and key not in SECTIONS and key != "polars":
            raise InputError(sheet, f"[{key}]", f"one of the sections {', '.join(['[' + s + ']' for s in SECTIONS])}, [[polars]]", "an unknown section")
    _check_keys(sheet, "", top, TOP_LEVEL, optional=("description",))
    version = _check_value(sheet, "format_version", TOP_LEVEL["format_version"], top["format_version"])
    if version != FORMAT_VERSION:
        raise InputError(sheet, "format_version", f"{FORMAT_VERSION} (the version this reader knows)", version)
    name = _check_value(sheet, "name", TOP_LEVEL["name"], top["name"])
    description = _check_value(sheet, "description", TOP_LEVEL["description"], top.get("description", ""))

    values: dict[str, dict] = {}
    for sec, schema in SECTIONS.items():
        table = doc.get(sec)
        if not isinstance(table, dict):
            raise InputError(sheet, f"[{sec}]", f"a [{sec}] section with the keys {', '.join(schema)}", "missing section")
        _check_keys(sheet, sec, table, schema, optional=OPTIONAL.get(sec, ()))
        values[sec] = {_si_key(k): _check_value(sheet, f"{sec}.{k}", schema[k], table[k]) for k in schema if k in table}

    rotor, ctrl = values["rotor"], values["controller"]
    if not rotor["tip_radius"] > rotor["hub_radius"]:
        raise InputError(sheet, "rotor.tip_radius", f"more than rotor.hub_radius = {rotor['hub_radius']:g} m", rotor["tip_radius"])
    if not ctrl["max_pitch"] > ctrl["min_pitch"]:
        raise InputError(sheet, "controller.max_pitch_deg", "more than controller.min_pitch_deg", ctrl["max_pitch"] / DEG)
    if not ctrl["rated_rotor_speed"] >= ctrl["min_rotor_speed"]:
        raise InputError(sheet, "controller.rated_rotor_speed", "at least controller.min_rotor_speed", ctrl["rated_rotor_speed"])

    tables = values["tables"]
    planform = read_table(folder / tables["planform"], PLANFORM_COLUMNS, "tables.planform")
    _check_increasing(folder / tables["planform"], "span [m]", planform["span"], "stations along the blade")
    structure = read_table(folder / tables["structure"], STRUCTURE_COLUMNS, "tables.structure")
    _check_increasing(folder / tables["structure"], "span [m]", structure["span"], "stations along the blade")
    length = rotor["tip_radius"] - rotor["hub_radius"]
    for fname, tab in ((tables["planform"], planform), (tables["structure"], structure)):
        if abs(tab["span"][-1] - length) > 1e-3 * length:
            raise InputError(
                folder / fname, "span [m]",
                f"stations up to the blade length tip_radius − hub_radius = {length:.6g} m (within 0.1 %)",
                float(tab["span"][-1]),
            )

    tower = None
    if "tower" in tables:
        tpath = folder / tables["tower"]
        tower = read_table(tpath, TOWER_COLUMNS, "tables.tower")  # at least two rows
        _check_increasing(tpath, "height [m]", tower["height"], "heights along the tower")

    entries = doc.get("polars")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise InputError(sheet, "[[polars]]", "one or more [[polars]] entries with file, rel_thickness and name", "missing section")
    sets = []
    for k, entry in enumerate(entries, start=1):
        where = f"polars[{k}]"
        _check_keys(sheet, where, entry, POLAR_ENTRY)
        e = {key: _check_value(sheet, f"{where}.{key}", POLAR_ENTRY[key], entry[key]) for key in POLAR_ENTRY}
        ppath = folder / e["file"]
        tab = read_table(ppath, POLAR_COLUMNS, f"{where}.file")
        _check_increasing(ppath, "alpha [deg]", tab["alpha"], "angles of attack")
        lo, hi = tab["alpha"][0] / DEG, tab["alpha"][-1] / DEG
        if abs(lo + 180.0) > 1e-6 or abs(hi - 180.0) > 1e-6:
            raise InputError(ppath, "alpha [deg]", "angles covering −180…180 deg (first row −180, last row 180)", f"{lo:g}…{hi:g}")
        sets.append((e["rel_thickness"], e["name"], tab, ppath))
    sets.sort(key=lambda s: s[0])
    for (t0, _, _, _), (t1, _, _, p1) in zip(sets, sets[1:]):
        if t1 == t0:
            raise InputError(sheet, "polars.rel_thickness", "a different relative thickness for each polar", f"{t1:g} twice ({p1.name})")
    alpha = sets[0][2]["alpha"]
    for _, _, tab, _ in sets[1:]:
        alpha = np.union1d(alpha, tab["alpha"])
    polars = {
        "alpha": alpha,
        "rel_thickness": np.array([s[0] for s in sets]),
        "names": tuple(s[1] for s in sets),
        **{c: np.stack([np.interp(alpha, s[2]["alpha"], s[2][c]) for s in sets]) for c in ("cl", "cd", "cm")},
    }
    return TurbineData(
        path=folder, name=name, description=description, rotor=rotor, nacelle=values["nacelle"],
        drivetrain=values["drivetrain"], controller=ctrl, planform=planform, structure=structure,
        polars=polars, tower=tower,
    )


# --------------------------------------------------------------------------------------------------
# The JAX side.
# --------------------------------------------------------------------------------------------------


def build_turbine(data: TurbineData):
    """The JAX :class:`~harpy_jax.turbine.Turbine` from checked NumPy data (no further checks)."""
    import jax.numpy as jnp

    from ..turbine import (
        BladeStructure, ControllerData, Drivetrain, NacelleTower, Planform, Polars, Rotor, Tower, Turbine,
    )

    def arrays(d, names):
        return {k: jnp.asarray(np.asarray(d[k], dtype=np.float64)) for k in names}

    r = data.rotor
    rotor = Rotor(
        n_blades=int(r["n_blades"]), clockwise=bool(r["clockwise"]),
        **arrays(r, ("hub_radius", "tip_radius", "tilt", "cone", "overhang", "shaft_length", "hub_height", "tower_height")),
    )
    planform = Planform(**arrays(data.planform, [c[0] for c in PLANFORM_COLUMNS]))
    structure = BladeStructure(**arrays(data.structure, [c[0] for c in STRUCTURE_COLUMNS]))
    polars = Polars(**arrays(data.polars, ("alpha", "rel_thickness", "cl", "cd", "cm")))
    nacelle = NacelleTower(**arrays(data.nacelle, list(SECTIONS["nacelle"])))
    drivetrain = Drivetrain(**arrays(data.drivetrain, list(SECTIONS["drivetrain"])))
    controller = ControllerData(**arrays(data.controller, [_si_key(k) for k in SECTIONS["controller"]]))
    tower = None if data.tower is None else Tower(**arrays(data.tower, [c[0] for c in TOWER_COLUMNS]))
    return Turbine(
        name=data.name, rotor=rotor, planform=planform, polars=polars, structure=structure,
        nacelle=nacelle, drivetrain=drivetrain, controller=controller, tower=tower,
    )


def load_turbine(turbine: str | os.PathLike = "dtu_10mw"):
    """Load a turbine: a built-in name (``"dtu_10mw"``) or the path of a turbine folder.

    The built-in turbines are package data (``harpy_jax/turbines/<name>/``), so an installed
    package has them; a path to a folder (or to its ``turbine.toml``) loads a user's turbine.
    The folder is checked strictly (see :mod:`harpy_jax.io.turbine_format`).

    Returns:
        :class:`harpy_jax.Turbine`, all arrays SI/radians.
    """
    return build_turbine(read_turbine(turbine))


# --------------------------------------------------------------------------------------------------
# Writing (used by the converters): deterministic text, so a converter's output can be compared
# byte for byte with the committed folder.
# --------------------------------------------------------------------------------------------------


def fmt(x: float) -> str:
    """A number as written in our files: 12 significant digits, always readable as a float."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    s = format(float(x), ".12g")
    if s == "-0":
        s = "0"
    if not any(c in s for c in ".en"):
        s += ".0"
    return s


def write_table(path: Path, columns, data: dict[str, np.ndarray]) -> None:
    """Write a CSV table with the ``name [unit]`` header (values in the file's units)."""
    names = [c[0] for c in columns]
    n = {len(np.atleast_1d(data[k])) for k in names}
    if len(n) != 1:
        raise ValueError(f"columns of unequal length for {path.name}: {n}")
    lines = [",".join(header(columns))]
    for i in range(n.pop()):
        lines.append(",".join(fmt(data[k][i]) for k in names))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------------------------------
# The format's reference (turbines/README.md is this text; a test keeps the two equal).
# --------------------------------------------------------------------------------------------------

_CHECKS = {
    "positive": "> 0", "nonnegative": "≥ 0", "fraction": "0 < x ≤ 1", "any": "",
}


def format_reference() -> str:
    """Markdown describing every datasheet field and table column, from the schema above.

    ``python -c "from harpy_jax.io.turbine_format import format_reference; print(format_reference(), end='')"
    > harpy_jax/turbines/README.md`` regenerates the shipped README.
    """
    out = [
        "# The harpy-jax turbine format",
        "",
        "<!-- Generated from the schema in harpy_jax/io/turbine_format.py by format_reference(); do not edit. -->",
        "",
        "A turbine is a folder holding a datasheet `turbine.toml` (one field a line, each with a comment",
        "giving its unit and source) and CSV tables. `harpy_jax.load_turbine(\"dtu_10mw\")` loads a",
        "built-in turbine (this folder's subfolders, shipped as package data); `load_turbine(path)` loads",
        "a user's folder (or its `turbine.toml`).",
        "",
        "Units: SI throughout. Angles are in degrees in the files, and only where the key or column says",
        "so (`tilt_deg`, `twist [deg]`); the loader converts them to radians, so the model sees SI and",
        "radians only. Rotor speeds are in rad/s.",
        "",
        "The loader is strict. Each of these raises `harpy_jax.InputError` naming the file, the field",
        "and what was expected: an unknown or missing key or section, a value of the wrong type or out",
        "of range (a negative mass or stiffness), a missing, unknown or repeated table column or a",
        "column in another unit, a row with too few or too many cells, a non-numeric or non-finite",
        "cell, stations that do not increase strictly, planform or structure stations that do not end",
        "at the blade length `tip_radius − hub_radius` (within 0.1 %), a polar whose angles do not",
        "increase or do not run from −180° to 180°, two polars of the same relative thickness.",
        "",
        "## Datasheet `turbine.toml`",
        "",
        "Check: the range the loader enforces. Keys ending in `_deg` / `_deg_s` are read in degrees",
        "and stored without the suffix in radians (`tilt_deg` → `rotor.tilt`).",
        "",
    ]

    def field_rows(schema: dict[str, Field]):
        rows = ["| key | type | unit | check | meaning |", "|---|---|---|---|---|"]
        for key, f in schema.items():
            rows.append(f"| `{key}` | {f.kind} | {f.unit} | {_CHECKS[f.check]} | {f.meaning} |")
        return rows

    out += ["### Top level", "", *field_rows(TOP_LEVEL), "", "`description` is optional.", ""]
    for sec, schema in SECTIONS.items():
        out += [f"### `[{sec}]`", "", *field_rows(schema), ""]
        if sec in OPTIONAL:
            out += [f"Optional: {', '.join(f'`{k}`' for k in OPTIONAL[sec])}.", ""]
    out += [
        "### `[[polars]]` (one entry per airfoil polar table)",
        "",
        *field_rows(POLAR_ENTRY),
        "",
        "The polars are sorted by relative thickness and put on one α grid (the union of their",
        "angles, each set interpolated linearly onto it). Between sets the model interpolates",
        "linearly in relative thickness, as HAWC2 does.",
        "",
        "## Tables",
        "",
        "CSV, a header row naming each column as `name [unit]`, then one row of numbers per station.",
        "Columns may come in any order; all must be present, each with the unit given here.",
        "",
    ]
    for title, columns, note in (
        ("Planform (`[tables] planform`)", PLANFORM_COLUMNS, "Stations strictly increasing from the root, the last at the blade length."),
        ("Blade structure (`[tables] structure`)", STRUCTURE_COLUMNS, "Stations strictly increasing from the root, the last at the blade length. Offsets are in the chord frame of the station (HAWC2's st convention)."),
        ("Tower (`[tables] tower`, optional)", TOWER_COLUMNS, "At least two stations, heights strictly increasing; the radius is linear between them (see harpy_jax.wind.TowerShadow for beyond the ends). Without this table the turbine has no tower shadow (`[wind] tower_shadow = \"potential\"` is refused)."),
        ("Polar (`[[polars]] file`)", POLAR_COLUMNS, "Angles strictly increasing, first −180, last 180."),
    ):
        out += [f"### {title}", "", "| column | unit | check | meaning |", "|---|---|---|---|"]
        for name, unit, check, _to_si, meaning in columns:
            out.append(f"| `{name} [{unit}]` | {unit} | {_CHECKS[check]} | {meaning} |")
        out += ["", note, ""]
    out += [
        "## Built-in turbines",
        "",
        "- `dtu_10mw`: the DTU 10 MW RWT, written by `harpy convert hawc2 DTU_10MW_RWT_v9_stepwind.htc",
        "  OUT_DIR` from the HAWC2 model (`../shared/reference/DTU_10MW_RWT/hawc2_model`) and the thesis's",
        "  `WT_general_properties.xlsx` for what the htc does not hold (tower-top and shaft springs of",
        "  thesis §2.5, controller gains). Nacelle and hub masses and inertias are the htc's",
        "  concentrated masses (the xlsx's differ by < 0.01 %). The tower table is the htc's",
        "  `tower_shadow_potential_2` radii (the converter falls back on half the tower's `aerodrag`",
        "  diameters). A test proves the converter still writes this folder byte for byte.",
        "",
    ]
    return "\n".join(out)
