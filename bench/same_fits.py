"""Do two rrfit binaries make the same fits? For restructurings that must leave every result
bit-identical: runs one set of fits with each binary and compares every field of every fit
report except wall-clock times (each trace by its deltas: the steps of parallel refinements
come in the order they finish, so only the first and last are compared).

    python3 bench/same_fits.py BEFORE_BIN AFTER_BIN [--backend cpu] [--seeds 1,2]

The set: a study of the four bundled in-plane files (every material, wavelength, channel and
joint fit), and single fits that take the other paths: a hemisphere 'all' fit (coarse search
subset), group weights, fixed and bounded parameters, the classic and Priest-Germer models.
Exit 0 when every fit is the same, 1 with the differences otherwise.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "examples" / "data"
STUDY_FILES = ["glossy_paint_rr_abc.csv", "polished_metal_rr_gauss.csv",
               "rough_dielectric_facet_cauchy.csv", "nist_ptfe_inplane.csv"]
FITS = [
    ["--polarization", "pp", "--wavelength", "0.633", "--mode", "all",
     str(DATA / "nist_ptfe_hemisphere.csv")],
    ["--polarization", "ss", "--wavelength", "1.064", "--weights", "groups",
     str(DATA / "nist_ptfe_hemisphere.csv")],
    ["--polarization", "pp", "--fix", "kappa=0", "--bounds", "n=1.2:3",
     str(DATA / "glossy_paint_rr_abc.csv")],
    ["--polarization", "pp", "--model", "classic", str(DATA / "polished_metal_rr_gauss.csv")],
    ["--polarization", "ss", "--model", "priest-germer",
     str(DATA / "rough_dielectric_facet_cauchy.csv")],
    ["--channels", "ss,pp", "--mode", "all", str(DATA / "glossy_paint_rr_abc.csv")],
]
TIME_KEYS = {"setup_s", "time_s", "phase_s", "total_s", "steps_s", "fit_time_s", "mean_fit_s"}


def comparable(v):
    if isinstance(v, dict):
        return {k: (([x[0][1], x[-1][1]] if x else []) if k == "trace" else comparable(x))
                for k, x in v.items() if k not in TIME_KEYS}
    if isinstance(v, list):
        return [comparable(x) for x in v]
    return v


def run(binary, args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{binary} {' '.join(args)} failed: {out.stderr}")


def fits_of(binary, work, backend, seed):
    """Every comparable report of one binary: the study's report.json and each fit's JSON."""
    docs = {}
    work.mkdir(parents=True)
    study = work / "study"
    run(binary, ["study", "--backend", backend, "--seed", seed, "--quiet", "--out", str(study),
                 *(str(DATA / f) for f in STUDY_FILES)])
    docs["study"] = comparable(json.loads((study / "report.json").read_text())["scenes"])
    for i, args in enumerate(FITS):
        path = work / f"fit{i}.json"
        run(binary, ["fit", *args, "--backend", backend, "--seed", seed, "--quiet",
                     "--json", str(path)])
        docs[" ".join(args)] = comparable(json.loads(path.read_text())["fits"])
    return docs


def count_fits(doc):
    if isinstance(doc, dict):
        return (1 if "log_error" in doc and "params" in doc else 0) + sum(
            count_fits(v) for v in doc.values())
    if isinstance(doc, list):
        return sum(count_fits(v) for v in doc)
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--seeds", default="1")
    a = ap.parse_args()
    same = True
    for seed in a.seeds.split(","):
        with tempfile.TemporaryDirectory() as d:
            before = fits_of(a.before, Path(d) / "before", a.backend, seed)
            after = fits_of(a.after, Path(d) / "after", a.backend, seed)
        n = count_fits(before)
        for key in before:
            if before[key] != after[key]:
                same = False
                print(f"seed {seed}: DIFFERENT: {key}")
        print(f"seed {seed}, backend {a.backend}: {n} fits, "
              f"{'all the same' if same else 'not all the same'}")
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
