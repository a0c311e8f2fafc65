"""Fit NIST's PTFE measurement with rrfit from Python, plot data and fit, and compare with a
100-start SciPy multistart written here (what one would write by hand in a notebook).

    python examples/python/fit_nist.py [--out fit_nist.png] [--wavelength 0.633]

Cells of a notebook, one after the other: load, fit, look, compare.
"""

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # a script; in a notebook, leave this out
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import least_squares

import rrfit

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "data" / "nist_ptfe_inplane.csv"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", default="fit_nist.png", help="the figure (PNG)")
parser.add_argument("--wavelength", type=float, default=0.633, help="micrometres")
parser.add_argument("--starts", type=int, default=100, help="starts of the SciPy multistart")
args = parser.parse_args()

# %% Load the data: a table, as pandas sees it.
data = rrfit.load(DATA)
frame = data.to_pandas()
print(data)
print(frame.groupby(["wavelength_um", "polarization"]).size().unstack())

# %% Where the search runs: a hardware GPU if there is one, else the CPU twin. Opening it
# (once per process) finds the adapter; the fits after that reuse it.
t0 = time.perf_counter()
backend = rrfit.open_backend("auto")
t_open = time.perf_counter() - t0
print(f"search on {backend['device']} ({backend['why']}), opened in {t_open:.3f} s")

# %% Fit the pp channel at one wavelength, all incident angles at once.
t0 = time.perf_counter()
report = rrfit.fit(data, polarization="pp", wavelength=args.wavelength, mode="all", seed=1)
t_rrfit = time.perf_counter() - t0
best = report["all"]
print(report)
print(f"rrfit: delta {best.log_error:.6f} in {t_rrfit:.3f} s on {report.backend['search']}")
print("  " + ", ".join(f"{k} = {v:.4g}" for k, v in best.params.items()))
for w in best.warnings:
    print(f"  warning: {w}")

# %% Look: data and fit against the signed scatter angle, one curve per incident angle.
scene = data.select("pp", wavelength=args.wavelength)
pts = scene.to_pandas()
fig, ax = plt.subplots(figsize=(7, 4.5))
lo, hi = pts.theta_s_deg.min(), pts.theta_s_deg.max()
grid = np.linspace(lo, hi, 300)  # the model over the measured span
for ti, group in pts.groupby("theta_i_deg"):
    line = ax.semilogy(group.theta_s_deg, group.brdf, "o", ms=3, label=f"{ti:g}°")[0]
    model = rrfit.evaluate(best, ti, grid, 0.0, polarization="pp")
    ax.semilogy(grid, model["f"], "-", color=line.get_color(), lw=1)
ax.set_xlabel("θs (deg, signed, in plane)")
ax.set_ylabel("BRDF (1/sr)")
ax.set_title(f"{scene.material}, {scene.wavelength_um} µm, pp: rrfit 'all' fit, "
             f"δ = {best.log_error:.4f}")
ax.legend(title="θi", fontsize=8)
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print(f"wrote {args.out}")

# %% Compare: the same model written with numpy, fitted by SciPy from random starts.
ti, ts, x = (np.radians(pts.theta_i_deg.to_numpy()), np.radians(pts.theta_s_deg.to_numpy()),
             pts.brdf.to_numpy())
ci, si, cs, ss = np.cos(ti), np.sin(ti), np.cos(ts), np.sin(ts)
tan2 = ((ss - si) / (ci + cs)) ** 2  # the half vector's tilt, in plane
lower = np.array([0.0, 0.0, 1e-6, 1.5, 1.0, 0.0])  # rho_d, rho_s, s, q, n, kappa (MODEL.md)
upper = np.array([1.0, 1000.0, 10.0, 10.0, 100.0, 100.0])


def ln_f_pp(p):
    """ln of the Rayleigh-Rice model's pp BRDF in plane (MODEL.md, thesis convention)."""
    rho_d, rho_s, s, q, n, kappa = p
    eps = complex(n, kappa) ** 2
    a_i, a_s = np.sqrt(eps - si**2), np.sqrt(eps - ss**2)
    g = (eps - 1) * (a_i * a_s - eps * si * ss) / ((eps * ci + a_i) * (eps * cs + a_s))
    ln_d = (math.log(q - 1) - math.log(2 * math.pi * s * s) + 2 * np.log1p(tan2)
            - q * np.log1p(tan2 / (2 * s * s)))
    with np.errstate(divide="ignore"):
        spec = np.log(rho_s) + ln_d + np.log(np.abs(g) ** 2 / 2) - 2 * np.log(ci + cs)
        return np.logaddexp(spec, np.log(rho_d / math.pi))


# The numpy model is rrfit's: the same f at rrfit's parameters.
ours = np.exp(ln_f_pp([best.params[k] for k in rrfit.PARAM_NAMES]))
theirs = rrfit.evaluate(best, pts.theta_i_deg, pts.theta_s_deg, 0.0, polarization="pp")["f"]
assert np.allclose(ours, theirs, rtol=1e-9), "the numpy model differs from rrfit's"

rng = np.random.default_rng(1)
t0 = time.perf_counter()
peer_best = math.inf
for _ in range(args.starts):
    x0 = lower + rng.random(6) * (upper - lower)
    x0[2] = max(x0[2], 1e-3)  # s near 0 makes D overflow at the first step
    try:
        r = least_squares(lambda p: ln_f_pp(p) - np.log(x), x0, bounds=(lower, upper),
                          method="trf")
    except ValueError:  # a start where the model is not finite
        continue
    peer_best = min(peer_best, float(np.mean(np.abs(ln_f_pp(r.x) - np.log(x)))))
t_peer = time.perf_counter() - t0
print(f"SciPy, {args.starts} starts: best delta {peer_best:.6f} in {t_peer:.2f} s")
print(f"rrfit reached {'or beat' if best.log_error <= peer_best * 1.001 else 'NOT'} "
      f"the multistart's delta, {t_peer / t_rrfit:.1f}x faster "
      f"({t_peer / (t_rrfit + t_open):.1f}x counting the opening of the backend)")
