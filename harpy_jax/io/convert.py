"""Converters from other tools' turbine models into the harpy-jax turbine format.

:func:`hawc2_to_folder` turns a HAWC2 model (an htc file and the st/ae/pc files it names) into a
turbine folder (``turbines/README.md``); ``harpy convert hawc2 HTC OUT_DIR`` runs it. What HAWC2
does not hold — the thesis's equivalent tower-top springs k_tx, k_ty, G_tx, the drivetrain data and
the thesis's pitch controller data — comes from :class:`ThesisData`, whose defaults are the values
of the thesis's ``WT_general_properties.xlsx`` (or read from that file with ``xlsx=``).

Sources, field by field, are written as comments into the datasheet the converter makes.
Output is deterministic (12 significant digits), so a test can prove that the committed
``turbines/dtu_10mw/`` is what the converter gives.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._errors import InputError
from . import hawc2
from .turbine_format import (
    DATASHEET, FORMAT_VERSION, PLANFORM_COLUMNS, POLAR_COLUMNS, STRUCTURE_COLUMNS, TOWER_COLUMNS, fmt,
    write_table,
)

XLSX_NAME = "WT_general_properties.xlsx"


@dataclass(frozen=True)
class ThesisData:
    """Turbine data that an htc file does not hold; defaults are the DTU 10 MW values of the
    thesis's ``harpy_turbine_data/WT_general_properties.xlsx`` (sheet, row label in brackets).

    Attributes:
        k_tx, k_ty: tower-top linear springs [N/m] ('Overall', "Tower linear equivalent stiffness"
            1705652.82394341 N/m; thesis eq. 2.52 prints "1.706E+09 [Nm]", a unit slip).
        g_tx: tower-top tilt spring [N m/rad] ('Overall', "Tower angular equivalent stiffness",
            1e17: rigid).
        gearbox_ratio: [-] ('Overall', "Gearbox Ratio" 50; the 'Drive Train' sheet's "1" is not
            used: 1500.5 kg m² × 50² = 3.751e6 kg m², the htc's generator inertia on the low-speed
            shaft).
        generator_inertia: [kg m²] ('Drive Train', "Generator Inertia About Medium-Speed Shaft").
        min_pitch_deg, max_pitch_deg, max_pitch_rate_deg_s: ('Control', pitch_min, pitch_max,
            pitch_dot_max).
        kp, ki, kk_deg: the thesis's pitch PI gains and gain-scheduling angle ('Control', KP, KI, KK).
    """

    k_tx: float = 1705652.82394341
    k_ty: float = 1705652.82394341
    g_tx: float = 1e17
    gearbox_ratio: float = 50.0
    generator_inertia: float = 1500.5
    min_pitch_deg: float = 0.0
    max_pitch_deg: float = 25.0
    max_pitch_rate_deg_s: float = 8.0
    kp: float = 1.5
    ki: float = 0.64
    kk_deg: float = 14.0


# (attribute, sheet, row label) of each ThesisData field in WT_general_properties.xlsx.
XLSX_ROWS = {
    "k_tx": ("Overall", "Tower linear equivalent stiffness"),
    "k_ty": ("Overall", "Tower linear equivalent stiffness"),
    "g_tx": ("Overall", "Tower angular equivalent stiffness"),
    "gearbox_ratio": ("Overall", "Gearbox Ratio"),
    "generator_inertia": ("Drive Train", "Generator Inertia About Medium-Speed Shaft"),
    "min_pitch_deg": ("Control", "pitch_min"),
    "max_pitch_deg": ("Control", "pitch_max"),
    "max_pitch_rate_deg_s": ("Control", "pitch_dot_max"),
    "kp": ("Control", "KP"),
    "ki": ("Control", "KI"),
    "kk_deg": ("Control", "KK"),
}


def read_xlsx_rows(path: str | Path) -> dict[str, dict[str, float]]:
    """Rows ``label, value, ...`` of every sheet of the thesis's xlsx: sheet -> label -> value."""
    try:
        import openpyxl
    except ImportError as err:  # pragma: no cover - openpyxl is in the test extra
        raise InputError(path, "xlsx", "openpyxl installed to read an .xlsx file (pip install openpyxl)") from err
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file", "the thesis's WT_general_properties.xlsx", "no such file")
    wb = openpyxl.load_workbook(path, data_only=True, read_only=True)
    out: dict[str, dict[str, float]] = {}
    for ws in wb.worksheets:
        rows = {}
        for row in ws.iter_rows(values_only=True):
            if row and isinstance(row[0], str) and len(row) > 1 and isinstance(row[1], (int, float)):
                rows.setdefault(row[0].strip(), float(row[1]))
        out[ws.title] = rows
    return out


def thesis_data_from_xlsx(path: str | Path) -> ThesisData:
    """:class:`ThesisData` read from ``WT_general_properties.xlsx``."""
    rows = read_xlsx_rows(path)
    vals = {}
    for name, (sheet, label) in XLSX_ROWS.items():
        try:
            vals[name] = rows[sheet][label]
        except KeyError as err:
            raise InputError(path, f"{sheet}: {label}", "a row with that label and a number") from err
    return ThesisData(**vals)


# --------------------------------------------------------------------------------------------------
# The blade axis: HAWC2's c2_def as an Akima spline in curved length.
# --------------------------------------------------------------------------------------------------


class C2Spline:
    """The half-chord line of a HAWC2 body: x, y, z, twist as Akima splines of curved length.

    HAWC2 splines its c2_def sections (Akima) in the normalised curved length of the polyline;
    this does the same and evaluates at given z (the ae and st radii are z coordinates of the
    half-chord line: the DTU 10 MW's last ae/st radius 86.366 m is the c2_def's last z, its curved
    length being 86.50 m).
    """

    def __init__(self, c2_def: np.ndarray):
        from scipy.interpolate import Akima1DInterpolator

        c2 = np.asarray(c2_def, dtype=float)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c2[:, :3], axis=0), axis=1))])
        self.s = s / s[-1]
        self.z0, self.z1 = float(c2[0, 2]), float(c2[-1, 2])
        self._f = [Akima1DInterpolator(self.s, c2[:, k]) for k in range(4)]

    def at_z(self, z: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x [m], y [m], twist [deg] of the half-chord line where its z equals ``z``.

        ``z`` beyond the ends by at most ``tol`` m is clamped (the DTU 10 MW's ae tip is at
        86.366 m, its c2_def tip at 86.3655 m).
        """
        from scipy.optimize import brentq

        z = np.asarray(z, dtype=float)
        if np.any(z < self.z0 - tol) or np.any(z > self.z1 + tol):
            raise ValueError(f"z outside the c2_def {self.z0}..{self.z1}: {z.min()}..{z.max()}")
        fz = self._f[2]
        out = np.empty((3, len(z)))
        for i, zi in enumerate(np.clip(z, self.z0, self.z1)):
            if zi <= self.z0:
                si = 0.0
            elif zi >= self.z1:
                si = 1.0
            else:
                si = brentq(lambda t: float(fz(t)) - zi, 0.0, 1.0, xtol=1e-14, rtol=1e-15)
            out[:, i] = [float(self._f[0](si)), float(self._f[1](si)), float(self._f[3](si))]
        return out[0], out[1], out[2]


def planform_from_c2(chord, x_c2, y_c2, twist_hawc2_deg):
    """Pitch-axis position, pre-bend and twist from HAWC2 half-chord positions.

    HAWC2 places each section's half chord at (x_c2, y_c2) in the blade frame, whose z axis is the
    pitch axis; the chord is turned by the c2_def twist θ right-handed about z, the leading edge
    towards +x at θ = 0 (the DTU 10 MW's half chord lies at −x, aft of its 35 %-chord pitch axis),
    so the unit vector from leading to trailing edge is e = (−cos θ, −sin θ). The reference point
    stored is where the chord line crosses the blade frame's y–z plane (x = 0, so sweep = 0):
    P = c2 − (x_c2 / e_x) e. It lies (x_c2 / e_x) behind the half chord, at
    0.5 + x_c2 / (c cos θ) of the chord from the leading edge, with P_y = y_c2 − x_c2 tan θ.
    This is how the thesis's planform tables describe the blade (x = 0, pitch axis 35 % outboard).

    Returns:
        pitch_axis [-], prebend = P_y [m], sweep = P_x = 0 [m], twist β = −θ [deg] (towards feather).
    """
    th = np.radians(twist_hawc2_deg)
    x_c2, y_c2 = np.asarray(x_c2, dtype=float), np.asarray(y_c2, dtype=float)
    pitch_axis = 0.5 + x_c2 / (np.asarray(chord) * np.cos(th))
    prebend = y_c2 - x_c2 * np.tan(th)
    return pitch_axis, prebend, np.zeros_like(x_c2), -np.asarray(twist_hawc2_deg, dtype=float)


# --------------------------------------------------------------------------------------------------
# The converter.
# --------------------------------------------------------------------------------------------------


def _model_file(htc_path: Path, name: str, field: str) -> Path:
    """A file named in an htc: HAWC2 resolves it from the model folder (the htc's folder's parent)."""
    for base in (htc_path.parent.parent, htc_path.parent):
        p = base / name
        if p.is_file():
            return p
    raise InputError(
        htc_path, field,
        f"an existing file {name!r} relative to the model folder {htc_path.parent.parent} "
        "(HAWC2 file names are case-sensitive on Linux)", "no such file",
    )


def _dll_constants(htc: hawc2.HtcBlock, name: str) -> dict[int, float]:
    dll = htc.block("dll")
    if dll is None:
        return {}
    for blk in dll.blocks_named("type2_dll"):
        n = blk.get("name")
        if n is not None and n.values and n.values[0].lower() == name:
            init = blk.block("init")
            if init is None:
                return {}
            return {int(float(ln.values[0])): float(ln.values[1]) for ln in init.all("constant") if len(ln.values) >= 2}
    return {}


def _polar_file_name(profile_name: str, used: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "_", profile_name.split("(")[0].lower()).strip("_") or "polar"
    name, k = base, 2
    while name in used:
        name, k = f"{base}_{k}", k + 1
    used.add(name)
    return f"polars/{name}.csv"


def tower_radius_table(htc: hawc2.HtcBlock, htc_path: Path) -> tuple[dict[str, np.ndarray], str] | None:
    """The tower's radius along its height for the tower shadow, and where it came from.

    From the wind block's ``tower_shadow_potential_2`` (``radius z R`` lines, z the distance
    from the tower body's node 1, the tower base, along the tower), whatever
    ``tower_shadow_method`` says (the DTU 10 MW step-wind files hold the table with the method
    0, the DLB master file with 3); else half the diameters of the tower's ``aerodrag_element``
    (``sec z C_d D``); else None (no table).
    """
    wind = htc.block("wind")
    pot = wind.block("tower_shadow_potential_2") if wind is not None else None
    if pot is not None:
        link = pot.get("tower_mbdy_link")
        if link is None or not link.values or link.values[0].lower() != "tower":
            raise InputError(htc_path, f"wind: tower_shadow_potential_2 (line {pot.lineno})",
                             "tower_mbdy_link tower (heights along the tower body)", link.values if link else None)
        rows = [ln.floats(htc_path, 2) for ln in pot.all("radius")]
        what = f"htc wind tower_shadow_potential_2 (line {pot.lineno})"
    else:
        drag = htc.block("aerodrag")
        elems = [] if drag is None else [
            b for b in drag.blocks_named("aerodrag_element")
            if b.get("mbdy_name") is not None and b.get("mbdy_name").values[0].lower() == "tower"]
        if not elems:
            return None
        rows = [(z, 0.5 * d) for z, _cd, d in (ln.floats(htc_path, 3) for ln in elems[0].all("sec"))]
        what = f"half the htc aerodrag_element tower diameters (line {elems[0].lineno})"
    table = {"height": np.array([r[0] for r in rows]), "radius": np.array([r[1] for r in rows])}
    if len(rows) < 2 or np.any(np.diff(table["height"]) <= 0) or np.any(table["radius"] < 0):
        raise InputError(htc_path, what, "two or more stations of increasing height and non-negative radius",
                         rows)
    return table, what


def _integral_inverse(r, gip) -> float:
    """1 / ∫ dr / (G I_p): the torsional spring of a body (trapezoid over its st stations)."""
    return float(1.0 / np.trapezoid(1.0 / np.asarray(gip), np.asarray(r)))


def hawc2_to_folder(
    htc_path: str | Path,
    out_dir: str | Path,
    *,
    name: str = "dtu_10mw",
    blade: str = "blade1",
    thesis: ThesisData | None = None,
    xlsx: str | Path | None = None,
) -> Path:
    """Convert a HAWC2 model into a harpy-jax turbine folder.

    Args:
        htc_path: the htc file (its data files are found from the model folder, its parent's parent).
        out_dir: the folder to write (created; existing files of the same names are replaced).
        name: the turbine's name in the datasheet.
        blade: the main body whose c2_def, st set and ae set give the blade.
        thesis: data the htc does not hold (:class:`ThesisData`, defaults = the thesis's xlsx).
        xlsx: read ``thesis`` from this ``WT_general_properties.xlsx`` instead.

    Returns:
        The folder written.
    """
    htc_path, out = Path(htc_path), Path(out_dir)
    if xlsx is not None:
        thesis = thesis_data_from_xlsx(xlsx)
    thesis = thesis or ThesisData()
    htc = hawc2.read_htc(htc_path)
    bodies = hawc2.main_bodies(htc, htc_path)
    frames = hawc2.body_frames(htc, bodies, htc_path)
    for body in ("tower", "towertop", "shaft", blade):
        if body not in bodies or body not in frames:
            raise InputError(htc_path, f"main_body {body}", "a main body of that name, placed in the orientation block")
    hub = frames[blade].parent[0] if frames[blade].parent else None
    if hub not in bodies:
        raise InputError(htc_path, f"orientation: {blade}", "a blade attached to a hub main body")

    # ---- geometry from the orientation chain (HAWC2 global frame: z down, y downwind) ----
    f_shaft, f_blade = frames["shaft"], frames[blade]
    shaft_axis = f_shaft.axes[:, 2]
    rotor_centre = f_shaft.point(bodies["shaft"].c2_def[-1, :3] - bodies["shaft"].c2_def[0, :3])
    tower_base = frames["tower"].origin
    tilt = math.degrees(math.asin(-shaft_axis[2]))
    cone = math.degrees(math.asin(float(f_blade.axes[:, 2] @ shaft_axis)))
    shaft_length = float(np.linalg.norm(rotor_centre - f_shaft.origin))
    hub_height = float(tower_base[2] - rotor_centre[2])
    tower_height = float(tower_base[2] - f_shaft.origin[2])
    overhang = float(np.linalg.norm((rotor_centre - tower_base)[:2]))
    hub_radius = float(np.linalg.norm(f_blade.origin - rotor_centre))
    bl = bodies[blade]
    blade_length = float(bl.c2_def[-1, 2] - bl.c2_def[0, 2])
    rotvec = f_shaft.initial_rotation
    clockwise = True if rotvec is None else bool((f_shaft.axes @ rotvec)[1] > 0)
    aero = htc.block("aero")
    if aero is None:
        raise InputError(htc_path, "aero", "a 'begin aero;' block (nblades, ae_filename, pc_filename)")
    nb = aero.get("nblades")
    n_blades = int(float(nb.values[0])) if nb is not None else 3

    # ---- blade: planform at the ae sections, structure from the st set the htc names ----
    ae_file = _model_file(htc_path, aero.get("ae_filename").values[0], "aero.ae_filename")
    pc_file = _model_file(htc_path, aero.get("pc_filename").values[0], "aero.pc_filename")
    ae_sets = aero.get("ae_sets")
    blade_no = 1
    link_lines = aero.all("link")
    for ln in link_lines:
        if len(ln.values) >= 3 and ln.values[2].lower() == blade:
            blade_no = int(float(ln.values[0]))
    ae_set = int(float(ae_sets.values[blade_no - 1])) if ae_sets is not None else 1
    ae = hawc2.read_ae(ae_file, ae_set)
    pc_sets = set(ae.pc_set.tolist())
    if len(pc_sets) != 1:
        raise InputError(ae_file, f"set {ae_set} pc set column", "one pc set for the whole blade", sorted(pc_sets))
    profiles = hawc2.read_pc(pc_file, pc_sets.pop())
    spline = C2Spline(bl.c2_def)
    z0 = bl.c2_def[0, 2]
    xc, yc, tw = spline.at_z(ae.r + z0)
    pitch_axis, prebend, sweep, twist = planform_from_c2(ae.chord, xc, yc, tw)
    planform = {
        "span": ae.r, "chord": ae.chord, "twist": twist, "rel_thickness": ae.thickness_pct / 100.0,
        "pitch_axis": pitch_axis, "prebend": prebend, "sweep": sweep,
    }
    st_file = _model_file(htc_path, bl.st_filename, f"main_body {blade}: timoschenko_input filename")
    st = hawc2.read_st(st_file, *bl.st_set)
    _, _, tw_st = spline.at_z(st["r"] + z0)
    structure = {
        "span": st["r"], "mass": st["m"], "ei_flap": st["E"] * st["I_x"], "ei_edge": st["E"] * st["I_y"],
        "gj": st["G"] * st["I_p"], "ea": st["E"] * st["A"], "structural_twist": st["pitch"],
        "chord_twist": -tw_st, "x_cg": st["x_cg"], "y_cg": st["y_cg"], "x_e": st["x_e"], "y_e": st["y_e"],
        "x_sh": st["x_sh"], "y_sh": st["y_sh"], "ri_x": st["ri_x"], "ri_y": st["ri_y"],
        "ga_x": st["k_x"] * st["G"] * st["A"], "ga_y": st["k_y"] * st["G"] * st["A"],
    }

    # ---- springs (thesis §2.5) ----
    tw_file = _model_file(htc_path, bodies["tower"].st_filename, "main_body tower: timoschenko_input filename")
    tower_st = hawc2.read_st(tw_file, *bodies["tower"].st_set)
    g_tz = _integral_inverse(tower_st["r"], tower_st["G"] * tower_st["I_p"])
    sh_file = _model_file(htc_path, bodies["shaft"].st_filename, "main_body shaft: timoschenko_input filename")
    shaft_st = hawc2.read_st(sh_file, *bodies["shaft"].st_set)
    g_sy = _integral_inverse(shaft_st["r"], shaft_st["G"] * shaft_st["I_p"])

    # ---- masses: the htc's concentrated masses ----
    tt = bodies["towertop"].concentrated_masses
    if tt.shape[0] != 1:
        raise InputError(htc_path, "main_body towertop: concentrated_mass", "one concentrated mass (the nacelle)", tt.shape[0])
    sh = bodies["shaft"].concentrated_masses
    hubm = sh[sh[:, 4] > 0]
    gen = sh[sh[:, 4] == 0]
    if hubm.shape[0] != 1:
        raise InputError(htc_path, "main_body shaft: concentrated_mass", "one concentrated mass with mass > 0 (the hub)", hubm.shape[0])
    nac, hubm = tt[0], hubm[0]
    gen_lss = float(gen[:, 7].sum()) if gen.shape[0] else float("nan")

    # ---- controller and drivetrain from the dll init blocks ----
    ctrl = _dll_constants(htc, "dtu_we_controller")
    servo = _dll_constants(htc, "generator_servo")
    pitch = _dll_constants(htc, "servo_with_limits")
    for need in (1, 2, 3):
        if need not in ctrl:
            raise InputError(htc_path, f"dll dtu_we_controller init constant {need}", "rated power [kW], min and rated rotor speed [rad/s]")
    if 4 not in servo:
        raise InputError(htc_path, "dll generator_servo init constant 4", "the generator efficiency [-]")

    tower_table = tower_radius_table(htc, htc_path)

    # ---- write ----
    out.mkdir(parents=True, exist_ok=True)
    if tower_table is not None:
        write_table(out / "tower.csv", TOWER_COLUMNS, tower_table[0])
    write_table(out / "planform.csv", PLANFORM_COLUMNS, planform)
    write_table(out / "blade_structure.csv", STRUCTURE_COLUMNS, structure)
    used: set[str] = set()
    polar_entries = []
    for p in profiles:
        fname = _polar_file_name(p.name, used)
        write_table(out / fname, POLAR_COLUMNS, {"alpha": p.alpha_deg, "cl": p.cl, "cd": p.cd, "cm": p.cm})
        polar_entries.append((fname, p.thickness_pct / 100.0, p.name))

    hname = htc_path.name
    t = thesis
    mass_blade = float(np.trapezoid(st["m"], st["r"]))
    lines = [
        f"# {name}: turbine datasheet in the harpy-jax format (fields: turbines/README.md).",
        f"# Written by `harpy convert hawc2 {hname} OUT_DIR` (harpy_jax/io/convert.py) from the HAWC2",
        f"# model {hname} and the files it names ({ae_file.name}, {pc_file.name}, {st_file.name},",
        f"# {tw_file.name}, {sh_file.name}); what the htc does not hold is from the thesis's",
        f"# {XLSX_NAME} (the converter's defaults; --xlsx reads that file). Re-run the converter",
        "# rather than editing by hand: a test proves this folder is what it gives.",
        "# SI units; angles in the unit the key names (_deg), converted to radians by the loader.",
        f"# Blade mass (trapezoid of {st_file.name} set {bl.st_set[0]}.{bl.st_set[1]}): {mass_blade:.1f} kg.",
    ]
    out_lines = list(lines)

    def field(key, value, comment):
        v = json.dumps(value, ensure_ascii=False) if isinstance(value, str) else fmt(value)
        out_lines.append(f"{key} = {v}".ljust(40) + f"  # {comment}")

    def section(title):
        out_lines.append("")
        out_lines.append(title)

    field("format_version", FORMAT_VERSION, "turbine format version [-]")
    field("name", name, "turbine name [-]")
    field("description", f"converted from HAWC2 {hname}", "provenance [-]")

    section("[rotor]")
    field("n_blades", n_blades, "number of blades [-]; htc aero nblades")
    field("hub_radius", hub_radius, f"blade root to rotor centre [m]; htc: hub c2_def length ({hub})")
    field("tip_radius", hub_radius + blade_length, f"hub_radius + blade length along its axis [m]; htc {blade} c2_def z end")
    field("tilt_deg", tilt, "shaft tilt, positive nose up [deg]; htc orientation shaft eulerang")
    field("cone_deg", cone, "blade cone, positive tips upwind (thesis θ_cone; xlsx says precone −2.5) [deg]; htc hub eulerang")
    field("overhang", overhang, "tower axis to rotor centre, horizontal [m]; shaft_length·cos(tilt)")
    field("shaft_length", shaft_length, "s_l: tower top O1 to rotor centre along the shaft [m]; htc shaft c2_def")
    field("hub_height", hub_height, "rotor centre above the ground [m]; tower_height + s_l·sin(tilt)")
    field("tower_height", tower_height, "h_t: O1 = shaft start above the ground [m]; htc tower + rigid towertop c2_def")
    field("clockwise", clockwise, "rotation seen from upwind [-]; htc shaft mbdy2_ini_rotvec_d1")

    section("[nacelle]")
    off = ", ".join(f"{v:g}" for v in nac[1:4])
    field("nacelle_mass", nac[4], f"nacelle mass [kg]; htc towertop concentrated_mass (xlsx: 446036); placed at O1 as in the thesis (the htc: ({off}) m from towertop node {nac[0]:g})")
    field("hub_mass", hubm[4], "hub mass [kg]; htc shaft concentrated_mass at the rotor centre (xlsx: 105520)")
    field("nacelle_inertia_tilt", nac[5], "about the lateral (tilt) axis [kg m^2]; htc towertop concentrated_mass Ixx (about its own centre of mass)")
    field("nacelle_inertia_yaw", nac[7], "about the vertical (yaw) axis [kg m^2]; htc towertop concentrated_mass Izz")
    field("nacelle_inertia_roll", nac[6], "about the fore-aft (roll) axis [kg m^2]; htc towertop concentrated_mass Iyy")
    field("hub_inertia", hubm[7], "hub about the shaft axis [kg m^2]; htc shaft concentrated_mass Izz (xlsx: 325671)")
    field("k_tx", t.k_tx, "tower-top fore-aft spring [N/m]; xlsx 'Tower linear equivalent stiffness' (eq. 2.52's 1.706E+09 is a unit slip)")
    field("k_ty", t.k_ty, "tower-top side-side spring [N/m]; as k_tx (thesis eq. 2.52)")
    field("g_tx", t.g_tx, "tower-top tilt spring [N m/rad]; xlsx 'Tower angular equivalent stiffness' (rigid)")
    field("g_tz", g_tz, f"tower-top yaw spring [N m/rad]; 1/∫dz/(G I_p) over {tw_file.name} set {bodies['tower'].st_set[0]}.{bodies['tower'].st_set[1]}, towertop rigid (eq. 2.49)")
    field("g_sy", g_sy, f"shaft torsion spring [N m/rad]; G I_p / s_l from {sh_file.name} set {bodies['shaft'].st_set[0]}.{bodies['shaft'].st_set[1]} (eq. 2.48)")

    section("[drivetrain]")
    field("gearbox_ratio", t.gearbox_ratio, "generator / rotor speed [-]; xlsx 'Overall' Gearbox Ratio")
    field("generator_inertia", t.generator_inertia, f"about the generator shaft [kg m^2]; xlsx 'Drive Train' (× ratio² = {t.generator_inertia * t.gearbox_ratio ** 2:.6g}, htc: {gen_lss:.6g} on the rotor shaft)")
    field("efficiency", servo[4], "generator efficiency [-]; htc generator_servo init constant 4 (xlsx: 94 %)")

    section("[controller]")
    field("rated_power", ctrl[1] * 1e3, "rated electrical power [W]; htc dtu_we_controller constant 1 (kW)")
    field("rated_rotor_speed", ctrl[3], "rated rotor speed [rad/s]; htc dtu_we_controller constant 3")
    field("min_rotor_speed", ctrl[2], "minimum rotor speed [rad/s]; htc dtu_we_controller constant 2")
    field("min_pitch_deg", t.min_pitch_deg, f"minimum pitch [deg]; xlsx 'Control' pitch_min (htc servo_with_limits: {pitch.get(6, float('nan')):g})")
    field("max_pitch_deg", t.max_pitch_deg, f"maximum pitch [deg]; xlsx 'Control' pitch_max (htc servo_with_limits: {pitch.get(7, float('nan')):g})")
    field("max_pitch_rate_deg_s", t.max_pitch_rate_deg_s, f"maximum pitch rate [deg/s]; xlsx 'Control' pitch_dot_max (htc: {ctrl.get(7, float('nan')):g})")
    field("kp", t.kp, f"pitch K_P [rad/(rad/s)]; xlsx 'Control' KP, the thesis's (DTU controller: {ctrl.get(16, float('nan')):g})")
    field("ki", t.ki, f"pitch K_I [rad/rad]; xlsx 'Control' KI, the thesis's (DTU controller: {ctrl.get(17, float('nan')):g})")
    field("kk_deg", t.kk_deg, f"gain-scheduling angle KK [deg]; xlsx 'Control' KK (DTU controller KK1 {ctrl.get(21, float('nan')):g}, KK2 {ctrl.get(22, float('nan')):g})")

    section("[tables]")
    field("planform", "planform.csv", f"planform at the {len(ae.r)} sections of {ae_file.name} set {ae_set}; twist/prebend/sweep from the {blade} c2_def")
    field("structure", "blade_structure.csv", f"{st_file.name} set {bl.st_set[0]}.{bl.st_set[1]} (EI = E·I, GJ = G·I_p, EA = E·A)")
    if tower_table is not None:
        field("tower", "tower.csv", f"tower radius against height above the base, for the tower shadow; {tower_table[1]}")

    for fname, tc, pname in polar_entries:
        section("[[polars]]")
        field("file", fname, f"polar table [-]; {pc_file.name} set {ae.pc_set[0]}")
        field("rel_thickness", tc, "relative thickness t/c [-]")
        field("name", pname, "airfoil name [-]")

    (out / DATASHEET).write_text("\n".join(out_lines) + "\n")
    return out
