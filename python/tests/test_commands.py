"""rrfit.synth, rrfit.cross and rrfit.study: the CLI's commands, the same files and tables."""

from __future__ import annotations

import json

import pytest

import rrfit
from conftest import GLOSSY, cli_report, run_cli

PARAMS = {"rho_d": 0.02, "rho_s": 0.5, "s": 0.1, "q": 2.5, "n": 1.6, "kappa": 0.3}


def test_synth_writes_the_cli_file(tmp_path):
    ours, theirs = tmp_path / "py.csv", tmp_path / "cli.csv"
    data = rrfit.synth(PARAMS, theta_i=[20, 60], theta_s="-80:80:5", channels=["ss", "pp"],
                       noise=0.03, seed=4, material="paint", wavelength=0.5, out=ours)
    run_cli("synth", "--params", ",".join(f"{k}={v}" for k, v in PARAMS.items()),
            "--theta-i", "20,60", "--theta-s", "-80:80:5", "--channels", "ss,pp",
            "--noise", "0.03", "--seed", "4", "--material", "paint", "--wavelength", "0.5",
            "--out", str(theirs))
    assert ours.read_bytes() == theirs.read_bytes()
    assert len(data) == 2 * 2 * 33 and data.materials() == ["paint"]
    in_memory = rrfit.synth(PARAMS, theta_i=[20, 60], theta_s="-80:80:5",
                            channels=["ss", "pp"], noise=0.03, seed=4, material="paint",
                            wavelength=0.5)
    assert in_memory.to_numpy()["brdf"].tolist() == data.to_numpy()["brdf"].tolist()


def test_synth_errors_are_input_errors(tmp_path):
    with pytest.raises(rrfit.InputError, match="--noise -1 must be >= 0"):
        rrfit.synth(PARAMS, noise=-1.0)
    with pytest.raises(rrfit.InputError, match="outside"):
        rrfit.synth(PARAMS, theta_i=[95])


def test_cross_is_the_cli_table(tmp_path):
    args = ("--mode", "per-angle", "--candidates", "512", "--top-k", "4", "--backend", "cpu")
    paths = []
    for ch in ("ss", "pp"):
        p = tmp_path / f"{ch}.json"
        p.write_text(json.dumps(cli_report(tmp_path, "--polarization", ch, *args, str(GLOSSY))))
        paths.append(p)
    table = rrfit.cross(paths, GLOSSY)
    printed = run_cli("cross", *map(str, paths), str(GLOSSY)).stdout
    assert str(table).splitlines() == printed.rstrip("\n").splitlines()
    frame = table.to_pandas()
    assert list(frame.columns) == table.header and len(frame) == len(table.rows)
    # Reports as objects give the same table.
    reports = [rrfit.FitReport(json.loads(p.read_text())) for p in paths]
    assert rrfit.cross(reports, rrfit.load(GLOSSY)).rows == table.rows


def test_cross_of_a_non_report_names_it(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(rrfit.InputError, match="bad.json: line 1: not an rrfit fit report"):
        rrfit.cross(bad, GLOSSY)


def test_a_study_writes_its_report_and_returns_it(tmp_path):
    out = tmp_path / "study"
    study = rrfit.study(GLOSSY, out=out, channels=["pp"], candidates=256, top_k=2,
                        backend="cpu")
    assert study.complete and study.report_md.is_file()
    doc = study.to_dict()
    assert doc == json.loads((out / "report.json").read_text())
    reports = study.reports()
    assert len(reports) == 1 and reports[0].scene["channels"] == ["pp"]
    # Every fit is the one `rrfit fit` makes with the same options.
    cli = cli_report(tmp_path, "--polarization", "pp", "--candidates", "256", "--top-k", "2",
                     "--backend", "cpu", str(GLOSSY))
    assert [f.params for f in reports[0]] == [f["params"] for f in cli["fits"]]


def test_a_study_of_a_missing_file_reports_the_failure(tmp_path):
    with pytest.raises(rrfit.RrfitError):
        rrfit.study(tmp_path / "none.csv", out=tmp_path / "s", backend="cpu")
