"""The turbine format and its strict loader (harpy_jax.io.turbine_format).

The strict-rule tests copy the shipped dtu_10mw folder into tmp_path, break one thing, and check
that the InputError names the file, the field and what was expected. They need no ../shared.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax import InputError
from harpy_jax.io.turbine_format import read_turbine

PKG_DTU = Path(hj.__file__).parent / "turbines" / "dtu_10mw"

# Blade mass of the DTU 10 MW RWT report (Bak et al., "Description of the DTU 10 MW Reference Wind
# Turbine", DTU Wind Energy Report-I-0092, 2013), as quoted by issue 2: 41,716 kg.
DTU_REPORT_BLADE_MASS_KG = 41716.0


@pytest.fixture(scope="module")
def dtu():
    return hj.load_turbine("dtu_10mw")


def test_load_by_name_returns_a_turbine(dtu):
    assert isinstance(dtu, hj.Turbine)
    assert dtu.name == "dtu_10mw"
    assert dtu.rotor.n_blades == 3 and dtu.rotor.clockwise is True
    # Radians inside: the datasheet's tilt_deg = 5.0 and cone_deg = 2.5.
    np.testing.assert_allclose(float(dtu.rotor.tilt), math.radians(5.0), rtol=1e-12)
    np.testing.assert_allclose(float(dtu.rotor.cone), math.radians(2.5), rtol=1e-12)
    np.testing.assert_allclose(float(dtu.controller.max_pitch_rate), math.radians(8.0), rtol=1e-12)
    assert dtu.structure.mass.dtype == jnp.float64
    assert dtu.planform.span.shape == (40,) and dtu.structure.span.shape == (51,)


def test_blade_mass_matches_the_dtu_report(dtu):
    mass = float(np.trapezoid(np.asarray(dtu.structure.mass), np.asarray(dtu.structure.span)))
    # Measured 41722.4 kg (+0.015 %).
    assert abs(mass / DTU_REPORT_BLADE_MASS_KG - 1.0) < 0.005, mass


def test_polars_on_one_grid_ordered_by_thickness(dtu):
    p = dtu.polars
    # The DTU sets share one 105-point grid, −180…180 deg in 5-deg steps outside ±45 deg or so.
    assert p.alpha.shape == (105,) and p.cl.shape == (6, 105)
    np.testing.assert_allclose([float(p.alpha[0]), float(p.alpha[-1])], [-math.pi, math.pi], rtol=1e-15)
    np.testing.assert_allclose(np.asarray(p.rel_thickness), [0.241, 0.301, 0.36, 0.48, 0.6, 1.0])
    assert np.all(np.diff(np.asarray(p.alpha)) > 0)


def test_load_by_path_equals_load_by_name(dtu, tmp_path):
    folder = shutil.copytree(PKG_DTU, tmp_path / "mine")
    mine = hj.load_turbine(folder)
    also = hj.load_turbine(folder / "turbine.toml")
    for a, b, c in zip(
        __import__("jax").tree_util.tree_leaves(dtu),
        __import__("jax").tree_util.tree_leaves(mine),
        __import__("jax").tree_util.tree_leaves(also),
    ):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_unknown_builtin_name_lists_the_choices():
    with pytest.raises(InputError) as e:
        hj.load_turbine("no_such_turbine")
    assert "no_such_turbine" in str(e.value) and "dtu_10mw" in str(e.value)


# --------------------------------------------------------------------------------------------------
# Strict rules: each breaks one thing in a copy of the folder and checks the message.
# --------------------------------------------------------------------------------------------------


@pytest.fixture
def folder(tmp_path) -> Path:
    return shutil.copytree(PKG_DTU, tmp_path / "t")


def _edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, f"test setup: {old!r} not in {path.name}"
    path.write_text(text.replace(old, new, count))


def _csv_rows(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _raises(folder: Path, file: str, field: str, expected: str) -> InputError:
    """Load the folder; the error must name this file, this field, and contain this expectation."""
    with pytest.raises(InputError) as info:
        read_turbine(folder)
    err = info.value
    assert Path(err.path) == folder / file, str(err)
    assert err.field == field, str(err)
    assert re.search(expected, err.expected), str(err)
    # The message a user sees carries all three.
    assert str(folder / file) in str(err) and f"'{field}'" in str(err) and err.expected in str(err)
    return err


def test_unknown_key(folder):
    _edit(folder / "turbine.toml", "[rotor]\n", "[rotor]\nrotor_speed = 1.0\n")
    err = _raises(folder, "turbine.toml", "rotor.rotor_speed", "one of the known keys of rotor: n_blades, hub_radius")
    assert err.got == "an unknown key"


def test_unknown_section(folder):
    _edit(folder / "turbine.toml", "[rotor]\n", "[tower]\nheight = 1.0\n\n[rotor]\n")
    _raises(folder, "turbine.toml", "[tower]", r"one of the sections \[rotor\]")


def test_missing_key(folder):
    text = (folder / "turbine.toml").read_text()
    (folder / "turbine.toml").write_text(re.sub(r"\nhub_height = [^\n]*", "", text))
    _raises(folder, "turbine.toml", "rotor.hub_height", r"a value: float \[m\] \(height of the rotor centre")


def test_missing_polar_entry_key(folder):
    text = (folder / "turbine.toml").read_text()
    (folder / "turbine.toml").write_text(text.replace("rel_thickness = 0.301", "", 1))
    _raises(folder, "turbine.toml", "polars[2].rel_thickness", r"a value: float \[-\]")


def test_wrong_type(folder):
    _edit(folder / "turbine.toml", "tilt_deg = 5.0", 'tilt_deg = "5 deg"')
    _raises(folder, "turbine.toml", "rotor.tilt_deg", r"a number: float \[deg\]")
    (folder / "turbine.toml").write_text((PKG_DTU / "turbine.toml").read_text().replace("n_blades = 3", "n_blades = 3.0"))
    _raises(folder, "turbine.toml", "rotor.n_blades", "an integer")


def test_negative_mass_in_datasheet(folder):
    _edit(folder / "turbine.toml", "nacelle_mass = 446040.0", "nacelle_mass = -446040.0")
    _raises(folder, "turbine.toml", "nacelle.nacelle_mass", r"a non-negative number: float \[kg\]")


def test_negative_stiffness_in_datasheet(folder):
    _edit(folder / "turbine.toml", "g_sy = ", "g_sy = -")
    _raises(folder, "turbine.toml", "nacelle.g_sy", r"a positive number: float \[N m/rad\]")


def test_non_monotonic_planform_stations(folder):
    rows = _csv_rows(folder / "planform.csv")
    rows[5], rows[6] = rows[6], rows[5]  # data rows 5 and 6 are file rows 6 and 7
    (folder / "planform.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "planform.csv", "span [m] (row 7)", "strictly increasing stations along the blade")


def test_non_monotonic_structure_stations(folder):
    rows = _csv_rows(folder / "blade_structure.csv")
    rows[3] = rows[2]  # a repeated station
    (folder / "blade_structure.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "blade_structure.csv", "span [m] (row 4)", "strictly increasing")


def test_non_monotonic_polar_alpha(folder):
    path = folder / "polars" / "ffa_w3_360.csv"
    rows = _csv_rows(path)
    rows[10], rows[11] = rows[11], rows[10]
    path.write_text("\n".join(rows) + "\n")
    _raises(folder, "polars/ffa_w3_360.csv", "alpha [deg] (row 12)", "strictly increasing angles of attack")


def test_negative_mass_per_length(folder):
    rows = _csv_rows(folder / "blade_structure.csv")
    cells = rows[8].split(",")
    cells[1] = "-" + cells[1]
    rows[8] = ",".join(cells)
    (folder / "blade_structure.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "blade_structure.csv", "mass [kg/m] (row 9)", "non-negative values")


@pytest.mark.parametrize("column,index", [("ei_flap [N m^2]", 2), ("ei_edge [N m^2]", 3), ("gj [N m^2]", 4), ("ea [N]", 5)])
def test_negative_stiffness_in_structure(folder, column, index):
    rows = _csv_rows(folder / "blade_structure.csv")
    cells = rows[20].split(",")
    cells[index] = "-" + cells[index]
    rows[20] = ",".join(cells)
    (folder / "blade_structure.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "blade_structure.csv", f"{column} (row 21)", "positive values")


def test_polar_not_covering_the_circle(folder):
    path = folder / "polars" / "ffa_w3_241.csv"
    rows = _csv_rows(path)
    path.write_text("\n".join(rows[:-3]) + "\n")  # ends at 165 deg
    err = _raises(folder, "polars/ffa_w3_241.csv", "alpha [deg]", "angles covering −180…180 deg")
    assert err.got == "-180…165"


def test_ragged_row(folder):
    rows = _csv_rows(folder / "planform.csv")
    rows[12] = rows[12].rsplit(",", 1)[0]  # one cell short
    (folder / "planform.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "planform.csv", "row 13", "7 cells, one per header column")


def test_tables_of_mismatched_blade_length(folder):
    rows = _csv_rows(folder / "blade_structure.csv")
    (folder / "blade_structure.csv").write_text("\n".join(rows[:-5]) + "\n")  # stops at 78 m
    _raises(folder, "blade_structure.csv", "span [m]", r"stations up to the blade length tip_radius − hub_radius = 86.3655 m")


def test_missing_table_file(folder):
    (folder / "planform.csv").unlink()
    _raises(folder, "planform.csv", "tables.planform", "a CSV table file")


def test_missing_polar_file(folder):
    (folder / "polars" / "cylinder.csv").unlink()
    _raises(folder, "polars/cylinder.csv", "polars[6].file", "a CSV table file")


def test_missing_datasheet(folder):
    (folder / "turbine.toml").unlink()
    with pytest.raises(InputError) as info:
        read_turbine(folder)
    assert "turbine.toml" in info.value.path and info.value.field in ("turbine", "file")


def test_non_numeric_cell(folder):
    rows = _csv_rows(folder / "planform.csv")
    cells = rows[4].split(",")
    cells[1] = "5.4m"
    rows[4] = ",".join(cells)
    (folder / "planform.csv").write_text("\n".join(rows) + "\n")
    err = _raises(folder, "planform.csv", "chord [m] (row 5)", "a finite number")
    assert err.got == "5.4m"


def test_nan_cell(folder):
    path = folder / "polars" / "ffa_w3_301.csv"
    rows = _csv_rows(path)
    cells = rows[50].split(",")
    cells[2] = "nan"
    rows[50] = ",".join(cells)
    path.write_text("\n".join(rows) + "\n")
    _raises(folder, "polars/ffa_w3_301.csv", "cd [-] (row 51)", "a finite number")


def test_wrong_unit_in_header(folder):
    _edit(folder / "planform.csv", "twist [deg]", "twist [rad]")
    _raises(folder, "planform.csv", "column 'twist'", r"the unit \[deg\]")


def test_missing_column(folder):
    rows = _csv_rows(folder / "planform.csv")
    rows = [",".join(r.split(",")[:-1]) for r in rows]  # drop sweep
    (folder / "planform.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "planform.csv", "column 'sweep [m]'", "a column of that name in the header row")


def test_unknown_column(folder):
    rows = _csv_rows(folder / "planform.csv")
    rows = [r + (",x [m]" if k == 0 else ",0") for k, r in enumerate(rows)]
    (folder / "planform.csv").write_text("\n".join(rows) + "\n")
    _raises(folder, "planform.csv", "column 'x [m]'", "one of the columns span")


def test_repeated_thickness(folder):
    _edit(folder / "turbine.toml", "rel_thickness = 0.301", "rel_thickness = 0.241")
    _raises(folder, "turbine.toml", "polars.rel_thickness", "a different relative thickness for each polar")


def test_columns_in_any_order(folder):
    rows = [r.split(",") for r in _csv_rows(folder / "planform.csv")]
    (folder / "planform.csv").write_text("\n".join(",".join(r[::-1]) for r in rows) + "\n")
    a, b = read_turbine(PKG_DTU), read_turbine(folder)
    for k in a.planform:
        np.testing.assert_array_equal(a.planform[k], b.planform[k])


def test_union_alpha_grid(folder):
    # Thin one polar to every other angle: the common grid stays the union (all 105 angles), and
    # that set is linearly interpolated onto it.
    path = folder / "polars" / "ffa_w3_480.csv"
    rows = _csv_rows(path)
    kept = [rows[0]] + rows[1:-1:2] + [rows[-1]]
    path.write_text("\n".join(kept) + "\n")
    full, thin = read_turbine(PKG_DTU), read_turbine(folder)
    np.testing.assert_array_equal(full.polars["alpha"], thin.polars["alpha"])
    k = list(thin.polars["rel_thickness"]).index(0.48)
    a = full.polars["alpha"]
    assert len(a) % 2 == 1  # so a[::2] holds both ends, as the thinned file does
    np.testing.assert_allclose(thin.polars["cl"][k], np.interp(a, a[::2], full.polars["cl"][k][::2]), rtol=1e-14)
    assert not np.allclose(thin.polars["cl"][k], full.polars["cl"][k])


def test_shipped_format_readme_is_the_schema():
    """turbines/README.md documents every field: it is generated from the loader's schema."""
    from harpy_jax.io.turbine_format import SECTIONS, format_reference

    text = (PKG_DTU.parent / "README.md").read_text()
    assert text == format_reference(), "regenerate harpy_jax/turbines/README.md with format_reference()"
    for sec, schema in SECTIONS.items():
        assert f"### `[{sec}]`" in text
        for key, f in schema.items():
            assert f"| `{key}` | {f.kind} | {f.unit} |" in text


def test_tower_table_is_optional_and_checked(folder):
    """The tower table (for the tower shadow) may be left out; when given it needs two or more
    stations of increasing height and non-negative radii."""
    assert read_turbine(folder).tower["radius"].tolist() == [4.15, 2.75]
    _edit(folder / "turbine.toml", 'tower = "tower.csv"', 'tower = "no_tower.csv"')
    _raises(folder, "no_tower.csv", "tables.tower", "a CSV table file")
    _edit(folder / "turbine.toml", 'tower = "no_tower.csv"', "")
    assert read_turbine(folder).tower is None
    _edit(folder / "turbine.toml", "[tables]\n", '[tables]\ntower = "tower.csv"\n')
    (folder / "tower.csv").write_text("height [m],radius [m]\n0.0,4.15\n")
    _raises(folder, "tower.csv", "rows", "at least 2 rows")
    (folder / "tower.csv").write_text("height [m],radius [m]\n0.0,4.15\n115.63,-2.75\n")
    _raises(folder, "tower.csv", "radius [m] (row 3)", "non-negative values")
    (folder / "tower.csv").write_text("height [m],radius [m]\n115.63,2.75\n0.0,4.15\n")
    _raises(folder, "tower.csv", "height [m] (row 3)", "strictly increasing heights along the tower")
