"""rrfit.fit: the CLI's fits and report, from every kind of input, with the GIL released."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest

import rrfit
from conftest import GLOSSY, NIST_INPLANE, cli_report, gpu_or_skip, without_times

#: Small searches keep the suite quick; the results must still equal the CLI's exactly.
QUICK = ("--candidates", "1024", "--top-k", "8")


def quick(**kw):
    return dict(candidates=1024, top_k=8, **kw)


def test_a_fit_is_the_cli_report_number_for_number(tmp_path):
    report = rrfit.fit(str(GLOSSY), polarization="pp", seed=3, backend="cpu", **quick())
    cli = cli_report(tmp_path, "--polarization", "pp", "--seed", "3", "--backend", "cpu",
                     *QUICK, str(GLOSSY))
    assert without_times(report.to_dict()) == without_times(cli)
    assert [f.label for f in report] == ["20", "40", "60", "80", "all"]


def test_result_objects_carry_the_record():
    report = rrfit.fit(rrfit.load(GLOSSY), polarization="ss", mode="all", backend="cpu",
                       **quick())
    f = report["all"]
    rec = f.to_dict()
    assert f.params == rec["params"] and f.log_error == rec["log_error"]
    assert f.stderr == rec["stderr"] and f.stop_reason == rec["stop_reason"]
    assert [(c.a, c.b, c.r) for c in f.correlations] == [
        (c["a"], c["b"], c["r"]) for c in rec["correlations"]
    ]
    assert f.trace.shape == (len(rec["trace"]), 2)
    assert np.all(np.diff(f.trace[:, 1]) <= 0), "the trace is the best delta so far"
    assert f.basin_count >= 1 and f.n_points == 684
    assert report.backend["search"] == "cpu"
    with pytest.raises(KeyError, match="the fits are 'all'"):
        report["30"]


def test_a_scene_from_arrays_fits_as_the_file_does():
    data = rrfit.load(NIST_INPLANE)
    frame = data.to_pandas()
    pp = frame[(frame.polarization == "pp") & (frame.wavelength_um == 0.633)]
    scene = rrfit.Scene(pp.theta_i_deg.to_numpy(), pp.theta_s_deg.to_numpy(),
                        pp.phi_s_deg.to_numpy(), pp.brdf.to_numpy(), polarization="pp",
                        wavelength=0.633, material="NIST PTFE")
    from_arrays = rrfit.fit(scene, mode="all", backend="cpu", **quick())
    from_file = rrfit.fit(data, polarization="pp", wavelength=0.633, mode="all",
                          backend="cpu", **quick())
    from_frame = rrfit.fit(frame, polarization="pp", wavelength=0.633, mode="all",
                           backend="cpu", **quick())
    for r in (from_file, from_frame):
        assert r["all"].params == from_arrays["all"].params
        assert r["all"].log_error == from_arrays["all"].log_error


def test_options_reach_the_fit():
    report = rrfit.fit(GLOSSY, polarization="pp", mode="all", fix={"kappa": 0.0},
                       bounds={"n": (1.2, 2.0)}, backend="cpu", **quick())
    p = report["all"].params
    assert p["kappa"] == 0.0 and 1.2 <= p["n"] <= 2.0
    classic = rrfit.fit(GLOSSY, polarization="pp", mode="all", model="classic",
                        backend="cpu", **quick())
    assert classic["all"].model == "classic"


def test_a_joint_fit_warns_and_uses_the_mueller_convention():
    with pytest.warns(UserWarning, match="Mueller-consistent"):
        report = rrfit.fit(GLOSSY, channels=["ss", "pp"], mode="all", backend="cpu",
                           **quick())
    assert report.scene["convention"] == "mueller"
    assert report["all"].channels == ["ss", "pp"]


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(mode="every"), "mode=\"every\" is not one of"),
        (dict(candidates=0), "candidates 0 must be between 1 and 2\\^30"),
        (dict(top_k=0), "top-k must be at least 1"),
        (dict(model="lambert"), "model=\"lambert\""),
        (dict(backend="tpu"), "backend=\"tpu\" is not one of"),
        (dict(fix={"nn": 1.0}), "nn"),
    ],
)
def test_bad_options_raise_input_error(kw, match):
    with pytest.raises(rrfit.InputError, match=match):
        rrfit.fit(GLOSSY, polarization="pp", **kw)


def test_a_scene_with_selection_options_is_refused():
    scene = rrfit.load(GLOSSY).select("pp")
    with pytest.raises(rrfit.InputError, match="a Scene is already one"):
        rrfit.fit(scene, polarization="ss")


def test_progress_reaches_a_callable_and_a_tqdm_like_bar():
    seen = []
    rrfit.fit(GLOSSY, polarization="pp", backend="cpu",
              progress=lambda label, delta: seen.append((label, delta)), **quick())
    assert [label for label, _ in seen] == ["20", "40", "60", "80", "all"]

    class Bar:
        n = 0
        text = ""

        def update(self, k):
            self.n += k

        def set_postfix_str(self, s):
            self.text = s

    bar = Bar()
    rrfit.fit(GLOSSY, polarization="pp", mode="all", backend="cpu", progress=bar, **quick())
    assert bar.n == 1 and bar.text.startswith("all delta")


def test_an_exception_in_the_callback_is_raised_after_the_fits():
    def fail(label, delta):
        raise RuntimeError(f"stop at {label}")

    with pytest.raises(RuntimeError, match="stop at 20"):
        rrfit.fit(GLOSSY, polarization="pp", backend="cpu", progress=fail, **quick())


def test_the_gil_is_released_while_fitting():
    # With forced switches off, another thread runs only where the GIL is released: it
    # counts through the fit when rrfit.fit releases it, and not at all when it holds it.
    done = threading.Event()
    ticks = 0

    def count():
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0)  # gives the GIL back, so the main thread gets it between ticks

    scene = rrfit.load(GLOSSY).select("pp")  # loading releases the GIL too
    old = sys.getswitchinterval()
    sys.setswitchinterval(60.0)
    t = threading.Thread(target=count)
    t.start()
    try:
        before = ticks
        rrfit.fit(scene, backend="cpu", **quick())
        during = ticks - before
    finally:
        done.set()
        t.join()
        sys.setswitchinterval(old)
    assert during > 100, f"{during} ticks of another thread during the fit: the GIL was held"


def test_the_gpu_path_gives_the_cli_gpu_report(tmp_path):
    gpu_or_skip("test_the_gpu_path_gives_the_cli_gpu_report")
    report = rrfit.fit(GLOSSY, polarization="pp", seed=2, backend="gpu", **quick())
    cli = cli_report(tmp_path, "--polarization", "pp", "--seed", "2", "--backend", "gpu",
                     *QUICK, str(GLOSSY))
    assert report.backend["search"] == "gpu"
    assert without_times(report.to_dict()) == without_times(cli)


def test_no_warnings_from_a_plain_fit():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rrfit.fit(GLOSSY, polarization="pp", mode="all", backend="cpu", **quick())


def test_no_mesa_noise_on_stderr_without_a_runtime_dir():
    gpu_or_skip("test_no_mesa_noise_on_stderr_without_a_runtime_dir")
    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    code = (f"import rrfit; rrfit.fit({str(GLOSSY)!r}, polarization='pp', mode='all', "
            "candidates=64, top_k=1, backend='gpu')")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stderr == "", out.stderr


def test_progress_true_draws_a_tqdm_bar(capsys):
    # tqdm is a test requirement (python/requirements-test.txt).
    rrfit.fit(GLOSSY, polarization="pp", backend="cpu", progress=True, **quick())
    err = capsys.readouterr().err
    assert "5/5" in err, err
