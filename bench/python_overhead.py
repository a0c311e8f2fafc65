"""What `rrfit.fit` adds over the Rust fit it runs, measured side by side in one process.

    python bench/python_overhead.py [--repeats 20] [--backend cpu]

For each bundled scene, medians over the repeats of:
  * fit_s: the fits' own time as the report gives it (setup_s + the sum of time_s);
  * Rust around the fits: the wall time of the native call (`rrfit._rrfit.fit_scene`) less
    its fit_s: opening the backend, the JSON report;
  * Python on top: the wall time of `rrfit.fit` less its fit_s, less the above: the argument
    checks, the planned-fit count, parsing the report into result objects.
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import rrfit
from rrfit import _rrfit

ROOT = Path(__file__).resolve().parents[1]
SCENES = [
    ("glossy_paint_rr_abc.csv", dict(polarization="pp")),
    ("nist_ptfe_inplane.csv", dict(polarization="pp", wavelength=0.633)),
    ("nist_ptfe_hemisphere.csv", dict(polarization="ss", wavelength=0.633)),
]


def fit_seconds(report):
    return report.setup_s + sum(f.time_s for f in report.fits)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--mode", default="both")
    a = ap.parse_args()
    print(f"rrfit {rrfit.__version__}, backend {a.backend}, mode {a.mode}, {a.repeats} repeats")
    print("scene | points | fits | fit_s | Rust around the fits, ms | Python on top, ms")
    for name, select in SCENES:
        scene = rrfit.load(ROOT / "examples" / "data" / name).select(**select)
        fit, native_out, python_out = [], [], []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            text = _rrfit.fit_scene(scene._native, mode=a.mode, backend=a.backend)
            wall = time.perf_counter() - t0
            fit.append(fit_seconds(rrfit.FitReport(json.loads(text))))
            native_out.append(wall - fit[-1])
            t0 = time.perf_counter()
            report = rrfit.fit(scene, mode=a.mode, backend=a.backend)
            python_out.append(time.perf_counter() - t0 - fit_seconds(report))
        m = statistics.median
        print(f"{name} {select.get('polarization')} | {len(scene)} | {len(report.fits)} | "
              f"{m(fit):.4f} | {1e3 * m(native_out):.2f} | "
              f"{1e3 * (m(python_out) - m(native_out)):.2f}")


if __name__ == "__main__":
    main()
