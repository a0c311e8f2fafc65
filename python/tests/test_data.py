"""rrfit.load, rrfit.Data and rrfit.Scene: every layout, numpy and pandas out, arrays in with
the file's validation."""

from __future__ import annotations

import numpy as np
import pytest

import rrfit
from conftest import GLOSSY, MUELLER, NIST_INPLANE, run_cli


def test_load_gives_every_row_as_numpy_and_pandas():
    data = rrfit.load(GLOSSY)
    assert len(data) == 3420 and data.source == str(GLOSSY)
    cols = data.to_numpy()
    assert list(cols) == ["material", "wavelength_um", "polarization", "theta_i_deg",
                          "theta_s_deg", "phi_s_deg", "brdf", "line"]
    assert cols["brdf"].dtype == np.float64 and cols["brdf"].shape == (3420,)
    assert cols["line"][0] == 2 and cols["material"].dtype == object
    frame = data.to_pandas()
    assert frame.shape == (3420, 8)
    # The first data row as the file has it.
    first = GLOSSY.read_text().splitlines()[1].split(",")
    assert frame.iloc[0].polarization == first[2]
    assert frame.iloc[0].brdf == float(first[6])


def test_a_mueller_file_loads_with_its_label_and_the_cli_scene_list():
    data = rrfit.load(MUELLER, material="NIST PTFE", skip_bad=True)
    assert data.materials() == ["NIST PTFE"]
    assert sorted(data.channels()) == ["pp", "ps", "sp", "ss", "unpolarized"]
    assert data.wavelengths() == sorted(data.wavelengths())
    listed = run_cli("scenes", "--material", "NIST PTFE", "--skip-bad", str(MUELLER)).stdout
    for wl in data.wavelengths():
        assert f"{wl}" in listed


def test_the_data_written_back_is_the_file_csv(tmp_path):
    data = rrfit.load(NIST_INPLANE)
    out = tmp_path / "copy.csv"
    data.to_csv(out)
    assert rrfit.load(out).to_numpy()["brdf"].tolist() == data.to_numpy()["brdf"].tolist()


def test_columns_of_any_numeric_dtype_and_broadcast_shape_make_a_scene():
    ti = np.array([20, 20, 40, 40], dtype=np.int32)
    ts = [10.0, 30.0, 10.0, 30.0]
    brdf = np.array([0.2, 0.1, 0.3, 0.1], dtype=np.float32)
    scene = rrfit.Scene(ti, ts, 0, brdf, polarization="pp", wavelength=0.6328)
    assert len(scene) == 4 and scene.theta_i_deg == [20.0, 40.0]
    assert scene.groups == ["20", "40"] and scene.channels == ["pp"]
    pts = scene.to_numpy()
    assert pts["phi_s_deg"].tolist() == [0.0] * 4
    assert pts["brdf"].tolist() == brdf.astype(np.float64).tolist()
    grid = rrfit.Scene(np.array([[20.0], [40.0]]), np.array([[10.0, 30.0]]), 0.0,
                       np.full((2, 2), 0.1), polarization="ss", wavelength=1.0)
    assert len(grid) == 4 and grid.theta_i_deg == [20.0, 40.0]


def test_a_bad_value_names_its_row_and_column():
    with pytest.raises(rrfit.DataError) as e:
        rrfit.Scene([20.0, 30.0, 40.0], [10.0, 10.0, 10.0], 0.0, [0.1, -0.2, 0.1],
                    polarization="pp", wavelength=0.5)
    assert e.value.row == 1 and e.value.column == "brdf"
    assert str(e.value).startswith("row 1, column 'brdf': brdf = -0.2 is not positive")
    with pytest.raises(rrfit.DataError, match="row 0, column 'theta_s_deg'") as e:
        rrfit.Scene([20.0], [np.nan], 0.0, [0.1], polarization="pp", wavelength=0.5)
    with pytest.raises(rrfit.DataError, match="row 0, column 'polarization'"):
        rrfit.Scene([20.0], [10.0], 0.0, [0.1], polarization="rr", wavelength=0.5)


def test_duplicate_rows_are_named_by_row():
    with pytest.raises(rrfit.DataError, match="row 2: duplicate row: row 0 and row 2"):
        rrfit.Scene([20.0, 20.0, 20.0], [10.0, 20.0, 10.0], 0.0, [0.1, 0.2, 0.1],
                    polarization="pp", wavelength=0.5)


def test_shapes_and_types_that_do_not_fit_raise_input_error():
    with pytest.raises(rrfit.InputError, match="do not broadcast"):
        rrfit.Scene([20.0, 30.0], [10.0, 20.0, 30.0], 0.0, [0.1, 0.2],
                    polarization="pp", wavelength=0.5)
    with pytest.raises(rrfit.InputError, match="theta_i_deg: expected numbers"):
        rrfit.Scene(["a"], [10.0], 0.0, [0.1], polarization="pp", wavelength=0.5)
    with pytest.raises(rrfit.InputError, match="polarization: 1 values for 2 rows"):
        rrfit.Scene([20.0, 30.0], [10.0, 20.0], 0.0, [0.1, 0.2], polarization=["pp"],
                    wavelength=0.5)
    with pytest.raises(rrfit.InputError, match="missing column"):
        rrfit.Data.from_frame({"brdf": [0.1]})


def test_a_file_error_names_file_line_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    lines = GLOSSY.read_text().splitlines()[:4]
    cells = lines[2].split(",")
    cells[3] = "95"
    lines[2] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(rrfit.DataError) as e:
        rrfit.load(bad)
    assert (e.value.file, e.value.line, e.value.column, e.value.row) == (
        str(bad), 3, "theta_i_deg", None)
    assert str(e.value).startswith(f"{bad}:3: column 'theta_i_deg'")
    with pytest.raises(rrfit.DataError, match="cannot read"):
        rrfit.load(tmp_path / "missing.csv")


def test_selection_errors():
    data = rrfit.load(GLOSSY)
    with pytest.raises(rrfit.DataError, match="polarization|channel"):
        data.select()  # five channels: which one?
    with pytest.raises(rrfit.InputError, match="polarization=\"xx\""):
        data.select("xx")
    with pytest.raises(rrfit.InputError, match="exclude each other"):
        data.select("pp", channels=["ss", "pp"])
    scene = data.select("pp", theta_i=[40])
    assert scene.theta_i_deg == [40.0]
    binned = rrfit.load(NIST_INPLANE).select("pp", wavelength=0.633, theta_i_bins=30)
    assert all("-" in g for g in binned.groups)
