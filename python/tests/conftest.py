"""Shared fixtures: the repository's data, the `rrfit` binary (to compare with the CLI), and
the GPU policy of the Rust tests (RRFIT_REQUIRE_GPU=1 fails instead of skipping)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any, Dict, List

import pytest

import rrfit

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "examples" / "data"
GLOSSY = DATA / "glossy_paint_rr_abc.csv"
NIST_INPLANE = DATA / "nist_ptfe_inplane.csv"
MUELLER = DATA / "raw" / "PTFE.data.csv"

#: Keys of a report whose values are wall-clock times (they differ from run to run).
TIME_KEYS = ("setup_s", "time_s", "phase_s")


def rrfit_bin() -> Path:
    """The CLI built by `cargo test` (RRFIT_BIN overrides)."""
    given = os.environ.get("RRFIT_BIN")
    path = Path(given) if given else ROOT / "target" / "debug" / "rrfit"
    if not path.is_file():
        pytest.fail(f"no rrfit binary at {path}: build it (cargo build) or set RRFIT_BIN")
    return path


def run_cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    out = subprocess.run([str(rrfit_bin()), *args], capture_output=True, text=True)
    if check and out.returncode != 0:
        raise AssertionError(f"rrfit {' '.join(args)} failed: {out.stderr}")
    return out


def cli_report(tmp_path: Path, *args: str) -> Dict[str, Any]:
    """The JSON report of `rrfit fit ARGS --json ... --quiet`."""
    path = tmp_path / "cli.json"
    run_cli("fit", *args, "--quiet", "--json", str(path))
    return json.loads(path.read_text())


def without_times(doc: Any) -> Any:
    """A report with its wall-clock values removed and each trace reduced to its first and
    last delta (the steps between come in the order the parallel refinements finish)."""
    if isinstance(doc, dict):
        out = {}
        for k, v in doc.items():
            if k in TIME_KEYS:
                continue
            out[k] = [v[0][1], v[-1][1]] if k == "trace" else without_times(v)
        return out
    if isinstance(doc, list):
        return [without_times(v) for v in doc]
    return doc


def gpu_or_skip(test: str) -> None:
    """Skips a test that needs a GPU adapter when none opens, unless RRFIT_REQUIRE_GPU=1; a
    skip is recorded in RRFIT_GPU_SKIP_LOG for the test command's summary line."""
    try:
        rrfit.fit(rrfit.load(GLOSSY), polarization="pp", mode="all", candidates=64, top_k=1,
                  backend="gpu")
    except rrfit.GpuError as e:
        if os.environ.get("RRFIT_REQUIRE_GPU") == "1":
            pytest.fail(f"RRFIT_REQUIRE_GPU=1 but the GPU does not open: {e}")
        log = os.environ.get("RRFIT_GPU_SKIP_LOG")
        if log:
            with open(log, "a", encoding="utf-8") as f:
                f.write(f"python::{test}\tno GPU adapter\n")
        pytest.skip(f"no GPU adapter: {e}")


def columns_of(path: Path) -> List[str]:
    return path.read_text().splitlines()[0].split(",")
