"""rrfit.evaluate: the columns of `rrfit eval`, vectorized over numpy arrays."""

from __future__ import annotations

import numpy as np
import pytest

import rrfit
from conftest import run_cli

PARAMS = {"rho_d": 0.02, "rho_s": 0.5, "s": 0.1, "q": 2.5, "n": 1.6, "kappa": 0.3}
PARAMS_TEXT = ",".join(f"{k}={v}" for k, v in PARAMS.items())


@pytest.mark.parametrize("model", ["rr", "classic", "priest-germer"])
def test_evaluate_is_rrfit_eval(tmp_path, model):
    ti = np.array([0.0, 20.0, 45.0, 70.0, 60.0])
    ts = np.array([-30.0, 0.0, 10.0, 60.0, 40.0])
    ps = np.array([0.0, 0.0, 90.0, 0.0, 135.0])
    geom = tmp_path / "geometry.csv"
    geom.write_text("theta_i_deg,theta_s_deg,phi_s_deg\n"
                    + "".join(f"{a},{b},{c}\n" for a, b, c in zip(ti.tolist(), ts.tolist(), ps.tolist())))
    out = run_cli("eval", "--params", PARAMS_TEXT, "--polarization", "ps", "--model", model,
                  str(geom)).stdout.splitlines()
    names = out[0].split(",")
    cli = np.array([[float(x) for x in line.split(",")] for line in out[1:]])
    got = rrfit.evaluate(PARAMS, ti, ts, ps, polarization="ps", model=model)
    assert list(got) == names
    for k, name in enumerate(names):
        # The CLI prints 17 significant digits: equal to the last bit.
        assert got[name].tolist() == cli[:, k].tolist(), name


def test_shapes_broadcast_and_dtypes_convert():
    ti = np.array([[20], [60]], dtype=np.int64)
    ts = np.linspace(-80, 80, 7, dtype=np.float32)
    got = rrfit.evaluate(PARAMS, ti, ts, polarization="pp")
    assert all(v.shape == (2, 7) and v.dtype == np.float64 for v in got.values())
    one = rrfit.evaluate(PARAMS, 60.0, float(ts[3]), polarization="pp")
    assert one["f"].shape == () and one["f"] == got["f"][1, 3]
    assert np.all(got["phi_s_deg"] == 0.0)


def test_a_fit_result_and_a_string_are_parameters():
    report = rrfit.fit(rrfit.load(rrfit_file()), polarization="pp", mode="all",
                       candidates=256, top_k=2, backend="cpu")
    best = report["all"]
    a = rrfit.evaluate(best, 40.0, 20.0, polarization="pp")["f"]
    text = ",".join(f"{k}={v!r}" for k, v in best.params.items())
    assert rrfit.evaluate(text, 40.0, 20.0, polarization="pp")["f"] == a


def rrfit_file():
    from conftest import GLOSSY

    return GLOSSY


def test_bad_geometry_and_parameters_raise():
    with pytest.raises(rrfit.DataError, match="row 1, column 'theta_i_deg'"):
        rrfit.evaluate(PARAMS, [10.0, 91.0], 0.0, polarization="pp")
    with pytest.raises(rrfit.InputError, match="missing kappa"):
        rrfit.evaluate({k: v for k, v in PARAMS.items() if k != "kappa"}, 10.0, 0.0,
                       polarization="pp")
    with pytest.raises(rrfit.InputError, match="polarization=\"xy\""):
        rrfit.evaluate(PARAMS, 10.0, 0.0, polarization="xy")
    with pytest.raises(rrfit.InputError, match="do not broadcast"):
        rrfit.evaluate(PARAMS, [10.0, 20.0], [0.0, 1.0, 2.0], polarization="pp")
