#!/usr/bin/env python3
"""Acceptance benchmark of `rrfit fit` against a SciPy multistart peer.

For every scene (the bundled data sets in examples/data/ and synthetic scenes written by
`rrfit synth` from the thesis' parameter tables) and every fit of the thesis protocol
(one per incident angle and the 'all' fit, channels ss and pp, and their joint fit ss+pp in
the Mueller-consistent convention) this script

  * runs `rrfit fit ... --mode both --seed S` for seeds 1..N (default N = 10) with the default
    candidates / top-k, and once with 10x the candidates (rrfit rounds that up to a power of two),
  * runs the peer once per fit: scipy.optimize.least_squares(method="trf", bounds=...) on the
    residuals r_k = ln f_k - ln x_k from 100 seeded uniform random starts within the bounds,
    keeping the start with the lowest log error delta = mean |ln x - ln f| (thesis Eq. 29),

and prints a table (peer delta, rrfit worst delta over seeds, rrfit 10x delta, pass, times)
and a verdict against the targets of the fit issue:

  * accuracy: rrfit's delta <= 1.001 x min(peer delta, rrfit 10x delta) for 10 of 10 seeds,
  * speed: median rrfit wall time per fit <= 1/20 of the peer's.

The model (thesis Eq. 27, Rayleigh-Rice Q, Hyper-Cauchy D, thesis channel convention) is
re-implemented here in numpy and checked against `rrfit eval` to 1e-9 relative before anything
is timed. The peer uses an analytic Jacobian (d ln Q / d(n, kappa) from the holomorphic
derivative of the Q amplitude in n~ = n + i kappa), checked against central differences at start-up;
`--peer-jac 2-point` switches to SciPy's default finite differences.

Run from the repository root:  python3 bench/compare_scipy.py [--quick] [--out results.json]
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass

# The peer is single-threaded: OpenBLAS' worker threads, left to spin after the peer's calls,
# take CPU time from the rrfit runs between them (bench/README.md).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAM_NAMES = ("rho_d", "rho_s", "s", "q", "n", "kappa")
# Thesis Table 2, s >= 1e-6 (rrfit's defaults).
LOWER = np.array([0.0, 0.0, 1e-6, 1.5, 1.0, 0.0])
UPPER = np.array([1.0, 1000.0, 10.0, 10.0, 100.0, 100.0])
LN_PI = math.log(math.pi)
LN_2 = math.log(2.0)
PASS_FACTOR = 1.001
SPEED_TARGET = 20.0

# ---------------------------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------------------------


@dataclass
class Scene:
    name: str
    file: str  # path of the CSV (bundled or synthesized)
    channels: tuple
    material: str | None = None
    wavelength: float | None = None
    synth: dict | None = None  # parameters and angles when synthetic
    note: str = ""
    mode: str = "both"  # rrfit's --mode: "both" (per-angle and 'all') or "all"
    suite: str = "inplane"  # "inplane" (the default run) or "hemisphere" (--suite)


# The joint fit of the in-plane suite: one parameter set for ss and pp together, in the
# Mueller-consistent convention (`rrfit fit --channels ss,pp`).
JOINT = "ss+pp"

# Bundled data sets (examples/data/).
DATA_SCENES = [
    Scene("glossy_paint_rr_abc", "examples/data/glossy_paint_rr_abc.csv", ("ss", "pp", JOINT)),
    Scene("polished_metal_rr_gauss", "examples/data/polished_metal_rr_gauss.csv",
          ("ss", "pp", JOINT)),
    Scene("rough_dielectric_facet_cauchy", "examples/data/rough_dielectric_facet_cauchy.csv",
          ("ss", "pp", JOINT)),
    Scene("nist_ptfe_0.633", "examples/data/nist_ptfe_inplane.csv", ("ss", "pp", JOINT),
          material="NIST PTFE", wavelength=0.633),
]

# Synthetic scenes: thesis parameter sets (rho_d, rho_s, s, q, n, kappa) at the incident angles
# the thesis measured for that material. 'all' pp sets: Table 46 (MODEL.md 'Reference figures').
# Stiff sets: per-angle fits of the thesis (shared/seed/000_*.txt, Tables 28, 40, 42).
SYNTH_SETS = [
    ("PNT66_MWIR", (0.009, 2.127, 0.302, 2.914, 1.388, 0.030), "30,60",
     "Table 46 'all' pp"),
    ("STD00696_MWIR", (0.108, 32.243, 0.421, 3.302, 1.679, 0.000), "0,20,40,60,80",
     "Table 46 'all' pp"),
    ("PNT01014_NIR", (0.005, 0.651, 0.001, 1.500, 1.444, 0.021), "20,60,75",
     "Table 46 'all' pp: s = 0.001, q = 1.5 (lobe narrower than the 1 deg sampling)"),
    ("PNT01006_NIR", (0.437, 1.182, 0.004, 9.047, 1.489, 0.032), "20,60,75",
     "Table 46 'all' pp"),
    ("PNT36495_VIS", (0.283, 0.725, 1.179, 1.500, 1.000, 0.069), "30,60,85",
     "Table 46 'all' pp: diffuse, 85 deg incidence"),
    ("stiff_rho_s935", (0.004, 935.699, 0.001, 2.169, 1.577, 0.003), "20,60,75",
     "Table 42, PNT 01014 NIR pp 75 deg: rho_s = 935.7"),
    ("stiff_n100", (0.384, 0.063, 0.005, 10.000, 99.963, 100.000), "20,60,75",
     "Table 40, PNT 01006 NIR ss 20 deg: n = 99.96, kappa = 100, q = 10"),
    ("stiff_rho_s197", (0.123, 197.035, 0.873, 1.654, 1.000, 0.032), "20,40,60,80",
     "Table 28, PNT 36375 NIR ss 80 deg: rho_s = 197, n = 1"),
]
SYNTH_NOISE = 0.02
SYNTH_FLOOR = 1e-6
SYNTH_THETA_S = "-85:85:1"

# The whole-hemisphere NIST PTFE file (issue 14's acceptance): one 'all' fit per wavelength and
# channel over its six incident angles, most rows out of plane (--suite hemisphere).
HEMI_FILE = "examples/data/nist_ptfe_hemisphere.csv"
HEMI_WAVELENGTHS = (0.351, 0.532, 0.633, 1.064)
HEMI_SCENES = [
    Scene(f"nist_ptfe_hemisphere_{w}", HEMI_FILE, ("ss", "pp", "sp", "ps", "unpolarized"),
          material="NIST PTFE", wavelength=w, mode="all", suite="hemisphere",
          note="'all' fits, out of plane")
    for w in HEMI_WAVELENGTHS
]

QUICK_DATA = ("glossy_paint_rr_abc",)
QUICK_SYNTH = ("PNT01014_NIR", "stiff_n100")
QUICK_HEMI = ("nist_ptfe_hemisphere_0.633",)


def params_arg(p) -> str:
    return ",".join(f"{k}={float(v)!r}" for k, v in zip(PARAM_NAMES, p))


# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------


@dataclass
class Points:
    ti: np.ndarray  # degrees
    ts: np.ndarray
    ps: np.ndarray
    x: np.ndarray  # brdf

    def select(self, mask):
        return Points(self.ti[mask], self.ts[mask], self.ps[mask], self.x[mask])


def load_channel(path, channel, material=None, wavelength=None) -> Points:
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["polarization"].strip() != channel:
                continue
            if material is not None and r["material"].strip() != material:
                continue
            if wavelength is not None and abs(float(r["wavelength_um"]) - wavelength) > 1e-9:
                continue
            rows.append((float(r["theta_i_deg"]), float(r["theta_s_deg"]),
                         float(r["phi_s_deg"]), float(r["brdf"])))
    if not rows:
        raise SystemExit(f"no rows of channel {channel} in {path}")
    a = np.array(rows, dtype=np.float64)
    return Points(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


def read_geometry(path):
    with open(path, newline="") as fh:
        rows = [(float(r["theta_i_deg"]), float(r["theta_s_deg"]), float(r["phi_s_deg"]))
                for r in csv.DictReader(fh)]
    a = np.array(rows)
    return a[:, 0], a[:, 1], a[:, 2]


# ---------------------------------------------------------------------------------------------
# The model in numpy (thesis Eq. 27, thesis convention), vectorized over points
# ---------------------------------------------------------------------------------------------


def _ln(v):
    return math.log(v) if v > 0.0 else -math.inf


CHANNELS = ("ss", "sp", "ps", "pp", "unpolarized")
POLARIZED = ("ss", "sp", "ps", "pp")


class Model:
    """ln f of one channel at fixed geometry; residuals and an analytic Jacobian.

    f = rho_s D(th) (Q_ab / 2) / (cos ti + cos ts)^2 + rho_d / pi, formed as a log-sum-exp;
    unpolarized: Q = Q_ss + Q_sp + Q_ps + Q_pp (thesis Eq. 24). General geometry (MODEL.md):
    ts >= 0 with the azimuth ps out of plane, signed ts with ps = 0 in plane.
    ln D = ln(q-1) + (2q-2) ln(s sqrt2) - ln pi - 4 ln cos th - q ln(2 s^2 + tan^2 th), written
    (identically) as ln(q-1) - ln(2 pi s^2) + 2 ln(1 + tan^2 th) - q ln(1 + tan^2 th / (2 s^2)).
    """

    def __init__(self, ti_deg, ts_deg, ps_deg, channel, ln_x=None, convention="thesis"):
        if channel not in CHANNELS:
            raise ValueError(f"unknown channel {channel!r} (expected one of {CHANNELS})")
        self.channel = channel
        # ln c_s and ln c_d (MODEL.md): thesis c_s = 1/2, c_d = 1; Mueller-consistent polarized
        # channels c_s = 1, c_d = 1/2 (unpolarized as in the thesis).
        mueller = convention == "mueller" and channel in POLARIZED
        self.ln_cs, self.ln_cd = (0.0, -LN_2) if mueller else (-LN_2, 0.0)
        ti, ts, ps = np.radians(ti_deg), np.radians(ts_deg), np.radians(ps_deg)
        self.ci, self.si = np.cos(ti), np.sin(ti)
        self.cs, self.ss = np.cos(ts), np.sin(ts)
        self.cps, self.sps = np.cos(ps), np.sin(ps)
        # Half vector of w_i = (-sin ti, 0, cos ti), w_s = (sin ts cos ps, sin ts sin ps, cos ts).
        hx = self.ss * self.cps - self.si
        hy = self.ss * self.sps
        hz = self.ci + self.cs
        self.tan2 = (hx * hx + hy * hy) / (hz * hz)
        self.ln1p_tan2 = np.log1p(self.tan2)
        self.ln_cos_sum2 = 2.0 * np.log(hz)
        self.ci2, self.cs2 = self.ci * self.ci, self.cs * self.cs
        self.sisS = self.si * self.ss
        with np.errstate(divide="ignore"):
            self.ln_cps2 = 2.0 * np.log(np.abs(self.cps))
            self.ln_sps2 = 2.0 * np.log(np.abs(self.sps))
        self.ln_x = ln_x
        self._key = None

    # -- pieces -------------------------------------------------------------------------------
    def _ln_q_one(self, ch, em1, eps, a_i, a_s, want_jac):
        """ln Q_ab = ln |g_ab|^2 of one polarized channel and d ln g_ab / d eps (or None)."""
        ln_e2 = 2.0 * math.log(abs(em1)) if em1 != 0 else -math.inf
        if ch == "ss":
            d_i, d_s = self.ci + a_i, self.cs + a_s
            ln_q = ln_e2 + self.ln_cps2 - 2.0 * np.log(np.abs(d_i)) - 2.0 * np.log(np.abs(d_s))
            dg = (1.0 / em1 - 0.5 / (a_i * d_i) - 0.5 / (a_s * d_s)) if want_jac else None
        elif ch == "sp":
            d_i, d_s = self.ci + a_i, eps * self.cs + a_s
            ln_q = (ln_e2 + 2.0 * np.log(np.abs(a_s)) + self.ln_sps2
                    - 2.0 * np.log(np.abs(d_i)) - 2.0 * np.log(np.abs(d_s)))
            dg = (1.0 / em1 + 0.5 / (a_s * a_s) - 0.5 / (a_i * d_i)
                  - (self.cs + 0.5 / a_s) / d_s) if want_jac else None
        elif ch == "ps":
            d_i, d_s = eps * self.ci + a_i, self.cs + a_s
            ln_q = (ln_e2 + 2.0 * np.log(np.abs(a_i)) + self.ln_sps2
                    - 2.0 * np.log(np.abs(d_i)) - 2.0 * np.log(np.abs(d_s)))
            dg = (1.0 / em1 + 0.5 / (a_i * a_i) - (self.ci + 0.5 / a_i) / d_i
                  - 0.5 / (a_s * d_s)) if want_jac else None
        else:  # pp
            num = a_i * a_s * self.cps - eps * self.sisS
            d_i, d_s = eps * self.ci + a_i, eps * self.cs + a_s
            ln_q = (ln_e2 + 2.0 * np.log(np.abs(num)) - 2.0 * np.log(np.abs(d_i))
                    - 2.0 * np.log(np.abs(d_s)))
            dg = None
            if want_jac:
                dnum = 0.5 * self.cps * (a_s / a_i + a_i / a_s) - self.sisS
                dg = (1.0 / em1 + dnum / num - (self.ci + 0.5 / a_i) / d_i
                      - (self.cs + 0.5 / a_s) / d_s)
        return ln_q, dg

    def _ln_q(self, nt, em1, eps, a_i, a_s, want_jac):
        """ln Q of the channel and 2 d ln g / d n~ (Q = |g|^2 for a polarized channel): its real
        part is d ln Q / dn, its negated imaginary part d ln Q / dkappa (or None)."""
        if self.channel != "unpolarized":
            ln_q, dg = self._ln_q_one(self.channel, em1, eps, a_i, a_s, want_jac)
            return ln_q, (2.0 * 2.0 * nt * dg if want_jac else None)
        parts = [self._ln_q_one(c, em1, eps, a_i, a_s, want_jac) for c in POLARIZED]
        ln_qs = np.array([lq for lq, _ in parts])
        ln_q = np.logaddexp.reduce(ln_qs, axis=0)
        if not want_jac:
            return ln_q, None
        # d ln sum Q_c = sum_c (Q_c / Q) d ln Q_c; a channel with Q_c = 0 has weight 0.
        w = np.exp(ln_qs - ln_q)
        dq = sum(wc * 2.0 * 2.0 * nt * dg for wc, (_, dg) in zip(w, parts))
        return ln_q, dq

    def _eval(self, p, want_jac):
        rho_d, rho_s, s, q, n, kappa = (float(v) for v in p)
        nt = complex(n, kappa)
        em1 = complex((n - 1.0) * (n + 1.0) - kappa * kappa, 2.0 * n * kappa)  # eps - 1
        eps = em1 + 1.0
        a_i = np.sqrt(em1 + self.ci2)  # sqrt(eps - sin^2 ti), principal root
        a_s = np.sqrt(em1 + self.cs2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ln_q, dq = self._ln_q(nt, em1, eps, a_i, a_s, want_jac)
            two_s2 = 2.0 * s * s
            u = self.tan2 / two_s2
            log1p_u = np.log1p(u)
            ln_d = math.log(q - 1.0) - math.log(math.pi * two_s2) + 2.0 * self.ln1p_tan2 \
                - q * log1p_u
            # rho = 0 (a bound rrfit may report) gives ln = -inf, which logaddexp handles.
            ln_spec = _ln(rho_s) + ln_d + ln_q + self.ln_cs - self.ln_cos_sum2
            ln_diff = _ln(rho_d) - LN_PI + self.ln_cd
            ln_f = np.logaddexp(ln_spec, ln_diff)
            if not want_jac:
                return ln_f, None
            ws = np.exp(ln_spec - ln_f)  # specular share of f
            wd = np.exp(ln_diff - ln_f)
            jac = np.empty((ln_f.size, 6))
            jac[:, 0] = wd / rho_d
            jac[:, 1] = ws / rho_s
            jac[:, 2] = ws * (-2.0 / s + 2.0 * q * u / (s * (1.0 + u)))
            jac[:, 3] = ws * (1.0 / (q - 1.0) - log1p_u)
            jac[:, 4] = ws * dq.real  # d ln|g|^2 / dn = 2 Re(d ln g / dn~)
            jac[:, 5] = ws * (-dq.imag)  # d/dkappa = 2 Re(i d ln g / dn~)
        return ln_f, jac

    def ln_f(self, p):
        return self._eval(p, False)[0]

    def f(self, p):
        return np.exp(self.ln_f(p))

    # -- least-squares interface (caches the shared work of fun and jac) ----------------------
    def _cached(self, p):
        key = p.tobytes()
        if key != self._key:
            ln_f, jac = self._eval(p, True)
            r = ln_f - self.ln_x
            bad = ~np.isfinite(r)
            if bad.any():
                r = np.where(bad, 1e3, r)
                jac = np.where(bad[:, None], 0.0, jac)
            jac = np.nan_to_num(jac, nan=0.0, posinf=0.0, neginf=0.0)
            self._key, self._r, self._jac = key, r, jac
        return self._r, self._jac

    def resid(self, p):
        return self._cached(p)[0]

    def jac(self, p):
        return self._cached(p)[1]

    def resid_only(self, p):
        r = self.ln_f(p) - self.ln_x
        return np.where(np.isfinite(r), r, 1e3)

    def delta(self, p):
        e = np.abs(self.ln_f(p) - self.ln_x)
        return float(np.mean(e)) if np.all(np.isfinite(e)) else math.inf


class JointModel:
    """One parameter set over several channels' points (rrfit fit --channels ss,pp): the
    channels' residuals and Jacobians stacked, delta the mean over all their points."""

    def __init__(self, models):
        self.models = models
        self.ln_x = np.concatenate([m.ln_x for m in models])

    def ln_f(self, p):
        return np.concatenate([m.ln_f(p) for m in self.models])

    def resid(self, p):
        return np.concatenate([m.resid(p) for m in self.models])

    def jac(self, p):
        return np.vstack([m.jac(p) for m in self.models])

    def resid_only(self, p):
        return np.concatenate([m.resid_only(p) for m in self.models])

    delta = Model.delta


# ---------------------------------------------------------------------------------------------
# rrfit
# ---------------------------------------------------------------------------------------------


class Rrfit:
    def __init__(self, path, backend, env):
        self.path = path
        self.backend = backend
        self.env = env

    def run(self, args, capture=True):
        cmd = [self.path] + args
        p = subprocess.run(cmd, cwd=REPO, env=self.env, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
        return p.stdout

    def fit(self, scene: Scene, channel, seed, json_path, candidates=None):
        chs = ["--channels", ",".join(channel.split("+"))] if channel == JOINT \
            else ["--polarization", channel]
        a = ["fit", scene.file, *chs, "--mode", scene.mode,
             "--seed", str(seed), "--json", json_path, "--quiet"]
        if scene.material:
            a += ["--material", scene.material]
        if scene.wavelength is not None:
            a += ["--wavelength", repr(scene.wavelength)]
        if candidates:
            a += ["--candidates", str(candidates)]
        if self.backend:
            a += ["--backend", self.backend]
        t0 = time.perf_counter()
        self.run(a)
        wall = time.perf_counter() - t0
        with open(json_path) as fh:
            rep = json.load(fh)
        return rep, wall

    def eval_f(self, file, params, channel, convention="thesis"):
        return self.eval_columns(file, params, channel, convention)["f"]

    def eval_columns(self, file, params, channel, convention="thesis"):
        """Every column of `rrfit eval` (q_ss .. q_pp, d, f, ...) as arrays by name."""
        out = self.run(["eval", "--params", params_arg(params), "--polarization", channel,
                        "--convention", convention, file])
        lines = out.strip().splitlines()
        hdr = lines[0].split(",")
        vals = np.array([[float(v) for v in l.split(",")] for l in lines[1:]])
        return {h: vals[:, k] for k, h in enumerate(hdr)}


def fit_key(theta_i_list):
    return tuple(sorted(round(float(t), 9) for t in theta_i_list))


# ---------------------------------------------------------------------------------------------
# The peer
# ---------------------------------------------------------------------------------------------


class PeerRun:
    """The peer's multistart on one fit, runnable in chunks of starts (so that it can be
    interleaved with rrfit's seeds and both see the same machine load)."""

    def __init__(self, model: Model, starts, seed, jac_mode, x_scale, max_time=None):
        rng = np.random.default_rng(seed)
        x0s = rng.uniform(LOWER, UPPER, size=(starts, 6))
        # Uniform draws land on a bound with probability 0, but keep them strictly inside.
        span = UPPER - LOWER
        self.x0s = np.clip(x0s, LOWER + 1e-12 * span, UPPER - 1e-12 * span)
        self.model, self.jac_mode, self.x_scale, self.max_time = model, jac_mode, x_scale, max_time
        self.best = (math.inf, None, None)
        self.nfev = 0
        self.done = 0
        self.wall = 0.0
        self.capped = False

    def run(self, k):
        """Run the next k starts (fewer once the time cap is reached)."""
        model = self.model
        t0 = time.perf_counter()
        for x0 in self.x0s[self.done:self.done + k]:
            if self.capped:
                break
            if self.jac_mode == "analytic":
                res = least_squares(model.resid, x0, jac=model.jac, bounds=(LOWER, UPPER),
                                    method="trf", x_scale=self.x_scale)
            else:
                res = least_squares(model.resid_only, x0, jac="2-point", bounds=(LOWER, UPPER),
                                    method="trf", x_scale=self.x_scale)
            self.nfev += res.nfev
            self.done += 1
            d = model.delta(res.x)
            if d < self.best[0]:
                self.best = (d, res.x.copy(), res.status)
            if self.max_time is not None and self.wall + time.perf_counter() - t0 > self.max_time:
                self.capped = True
        self.wall += time.perf_counter() - t0

    def result(self):
        d, x, status = self.best
        return {"delta": d, "params": dict(zip(PARAM_NAMES, map(float, x))),
                "time_s": self.wall, "starts": self.done, "nfev": self.nfev, "status": int(status)}


def peer_fit(model: Model, starts, seed, jac_mode, x_scale, max_time=None):
    pr = PeerRun(model, starts, seed, jac_mode, x_scale, max_time)
    pr.run(starts)
    return pr.result()


# ---------------------------------------------------------------------------------------------
# Self-checks (before anything is timed)
# ---------------------------------------------------------------------------------------------

CHECK_PARAMS = [
    (0.025, 0.4, 0.016, 1.5, 1.3, 0.28),
    (0.009, 2.127, 0.302, 2.914, 1.388, 0.030),
    (0.384, 0.063, 0.005, 10.0, 99.963, 100.0),
    (0.004, 935.699, 0.001, 2.169, 1.577, 0.003),
    (0.283, 0.725, 1.179, 1.5, 1.0, 0.069),
    (1e-4, 3.0, 0.05, 4.0, 1.0 + 1e-7, 1e-6),
]


def check_model(rr: Rrfit, file, log, channels=("ss", "pp"), conventions=("thesis",)):
    ti, ts, ps = read_geometry(file)
    worst = 0.0
    for ch, conv in ((c, v) for c in channels for v in conventions):
        m = Model(ti, ts, ps, ch, convention=conv)
        for p in CHECK_PARAMS:
            ref = rr.eval_f(file, p, ch, conv)
            mine = m.f(np.array(p))
            rel = np.max(np.abs(mine - ref) / np.abs(ref))
            worst = max(worst, float(rel))
            if not rel <= 1e-9:
                i = int(np.argmax(np.abs(mine - ref) / np.abs(ref)))
                raise SystemExit(
                    f"model check FAILED: {ch} ({conv}) {params_arg(p)}: max rel diff {rel:.3e} at row {i} "
                    f"(theta_i {ti[i]}, theta_s {ts[i]}, phi_s {ps[i]}): numpy {mine[i]!r} vs "
                    f"rrfit {ref[i]!r}")
    chs = " and ".join(channels) if len(channels) == 2 else ", ".join(channels)
    shown = os.path.relpath(file, REPO) if file.startswith(REPO + os.sep) else file
    log(f"model check: numpy vs `rrfit eval` on {shown}, {chs} ({' and '.join(conventions)}), "
        f"{len(CHECK_PARAMS)} parameter sets x {len(ti)} rows: max rel diff {worst:.2e} "
        f"(<= 1e-9) OK")
    return worst


# Out-of-plane stress geometries for the hemisphere check, beside the data's own: grazing
# incidence and scatter, the azimuths where sin ps or cos ps vanish, both signs of ps.
STRESS_TI = (0.0, 0.001, 10.0, 45.0, 75.0, 85.0, 89.0)
STRESS_TS = (0.0, 5.0, 30.0, 60.0, 80.0, 89.0)
STRESS_PS = (-179.0, -135.0, -90.0, -30.0, 1e-3, 15.0, 60.0, 90.0, 120.0, 180.0)


def write_hemisphere_geometry(data_file, path):
    """The distinct geometries of data_file and the stress grid, as an `rrfit eval` input."""
    ti, ts, ps = read_geometry(data_file)
    rows = set(zip(ti.tolist(), ts.tolist(), ps.tolist()))
    rows |= {(a, b, c) for a in STRESS_TI for b in STRESS_TS for c in STRESS_PS}
    with open(path, "w") as fh:
        fh.write("theta_i_deg,theta_s_deg,phi_s_deg\n")
        for a, b, c in sorted(rows):
            fh.write(f"{a!r},{b!r},{c!r}\n")
    return path


def check_q_factors(rr: Rrfit, file, log):
    """Q_ss, Q_sp, Q_ps, Q_pp alone (no diffuse term to hide them) against `rrfit eval`'s
    q_* columns, at the index of every check set, where the factor is not zero by geometry."""
    ti, ts, ps = read_geometry(file)
    worst = 0.0
    for p in CHECK_PARAMS:
        cols = rr.eval_columns(file, p, "ss")
        for ch in POLARIZED:
            m = Model(ti, ts, ps, ch)
            n, kappa = p[4], p[5]
            nt = complex(n, kappa)
            em1 = complex((n - 1.0) * (n + 1.0) - kappa * kappa, 2.0 * n * kappa)
            with np.errstate(divide="ignore", invalid="ignore"):
                ln_q, _ = m._ln_q(nt, em1, em1 + 1.0, np.sqrt(em1 + m.ci2), np.sqrt(em1 + m.cs2),
                                  False)
            mine, ref = np.exp(ln_q), cols[f"q_{ch}"]
            live = ref > 0.0
            if not np.array_equal(live, mine > 0.0):
                raise SystemExit(f"Q check FAILED: {ch} {params_arg(p)}: zero at different rows")
            rel = np.abs(mine[live] - ref[live]) / ref[live]
            worst = max(worst, float(np.max(rel)))
            if not np.max(rel) <= 1e-9:
                i = np.flatnonzero(live)[int(np.argmax(rel))]
                raise SystemExit(
                    f"Q check FAILED: Q_{ch} {params_arg(p)}: max rel diff {np.max(rel):.3e} at "
                    f"(theta_i {ti[i]}, theta_s {ts[i]}, phi_s {ps[i]}): numpy {mine[i]!r} vs "
                    f"rrfit {ref[i]!r}")
    log(f"Q check: numpy Q_ss, Q_sp, Q_ps, Q_pp vs `rrfit eval` on {len(ti)} geometries x "
        f"{len(CHECK_PARAMS)} indices: max rel diff {worst:.2e} (<= 1e-9) OK")
    return worst


def check_jacobian(file, log, channels=("ss", "pp")):
    ti, ts, ps = read_geometry(file)
    worst = 0.0
    for ch in channels:
        m = Model(ti, ts, ps, ch, ln_x=np.zeros(len(ti)))
        for p in CHECK_PARAMS:
            p = np.array(p, dtype=float)
            _, jac = m._eval(p, True)
            num = np.empty_like(jac)
            for j in range(6):
                h = 1e-6 * max(abs(p[j]), 1e-3)
                if p[j] > LOWER[j]:
                    h = min(h, 0.01 * (p[j] - LOWER[j]))  # stay inside (n = 1 + 1e-7)
                lo = p.copy()
                hi = p.copy()
                lo[j] -= h
                hi[j] += h
                num[:, j] = (m.ln_f(hi) - m.ln_f(lo)) / (hi[j] - lo[j])
            scale = np.maximum(np.abs(num), 1.0 / np.maximum(np.abs(p), 1e-3))
            err = float(np.max(np.abs(jac - num) / scale))
            worst = max(worst, err)
    if not worst < 1e-4:
        raise SystemExit(f"Jacobian check FAILED: max scaled diff {worst:.2e}")
    log(f"Jacobian check: analytic vs central differences"
        + ("" if tuple(channels) == ("ss", "pp") else f" ({', '.join(channels)}, {len(ti)} rows)")
        + f", max scaled diff {worst:.1e} OK")
    return worst


# ---------------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------------


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_json_atomic(path, obj):
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".compare_scipy.", suffix=".json", dir=d)
    with os.fdopen(fd, "w") as fh:
        json.dump(obj, fh, indent=1, allow_nan=True)
        fh.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def fmt_d(d):
    if d is None:
        return "-"
    if not math.isfinite(d):
        return "inf"
    return f"{d:.6f}"


def fmt_t(t):
    return "-" if t is None else f"{t:.3f}"


class Bench:
    """rrfit's seeds, its 10x run and the peer on the fits of one scene-channel."""

    def __init__(self, rr: Rrfit, work, seeds, starts, x_scale, args, log):
        self.rr, self.work, self.seeds, self.starts = rr, work, seeds, starts
        self.x_scale, self.args, self.log = x_scale, args, log

    def _rrfit(self, s, ch, seed):
        return self.rr.fit(s, ch, seed, os.path.join(self.work, f"{s.name}_{ch}_seed{seed}.json"))[0]

    def _ten_x(self, s, ch):
        if not self.args.ten_x:
            return None
        jp = os.path.join(self.work, f"{s.name}_{ch}_10x.json")
        return self.rr.fit(s, ch, 1, jp, candidates=10 * self.args.candidates)[0]

    def _peer(self, model, tag, label):
        a = self.args
        pseed = [a.peer_seed, zlib.crc32(f"{tag}:{label}".encode())]
        return PeerRun(model, self.starts, pseed, a.peer_jac, self.x_scale, a.peer_max_time)

    def sequential(self, s, ch, pts):
        """All rrfit seeds and the 10x run, then the peer fit by fit (the in-plane suite)."""
        runs = [self._rrfit(s, ch, seed) for seed in range(1, self.seeds + 1)]
        ref10 = self._ten_x(s, ch)
        rows = []
        for fit0 in runs[0]["fits"]:
            label = fit0["label"]
            model, sub = fit_model(pts, ch, fit0)
            peer = None
            if label == "all" or self.args.peer_per_angle == "all":
                pr = self._peer(model, f"{s.name}:{ch}", label)
                pr.run(self.starts)
                peer = pr.result()
            rows.append(self._row(s, ch, label, runs, ref10, model, sub, peer))
        return rows

    def interleaved(self, s, ch, pts):
        """One 'all' fit: rrfit seed k, then the k-th share of the peer's starts, so that both
        see the same machine load (the hemisphere suite, whose peer runs take minutes)."""
        chunks = [len(c) for c in np.array_split(np.arange(self.starts), self.seeds)]
        runs, pr, model, sub = [], None, None, None
        for seed in range(1, self.seeds + 1):
            runs.append(self._rrfit(s, ch, seed))
            if pr is None:
                fit0 = runs[0]["fits"][0]
                model, sub = fit_model(pts, ch, fit0)
                pr = self._peer(model, f"{s.name}:{ch}", fit0["label"])
            pr.run(chunks[seed - 1])
        ref10 = self._ten_x(s, ch)
        return [self._row(s, ch, runs[0]["fits"][0]["label"], runs, ref10, model, sub,
                          pr.result())]

    def _row(self, s, ch, label, runs, ref10, model, sub, peer):
        per_seed = [next(f for f in rep["fits"] if f["label"] == label) for rep in runs]
        deltas = [f["log_error"] for f in per_seed]
        times = [f["time_s"] for f in per_seed]
        # Independent check of rrfit's reported delta at its own parameters.
        recheck = max(abs(model.delta(np.array([f["params"][k] for k in PARAM_NAMES]))
                          - f["log_error"]) / f["log_error"] for f in per_seed)
        fit10 = next(f for f in ref10["fits"] if f["label"] == label) if ref10 else None
        d10 = fit10["log_error"] if fit10 else None
        refs = [d for d in (peer["delta"] if peer else None, d10) if d is not None]
        ref = min(refs) if refs else None
        seed_pass = [d <= PASS_FACTOR * ref for d in deltas] if ref is not None else []
        worst = max(deltas)
        med_t = statistics.median(times)
        row = {
            "scene": s.name, "channel": ch, "label": label,
            "theta_i_deg": list(fit_key(per_seed[0]["theta_i_deg"])),
            "n_points": int(sub.x.size), "rrfit_n_points": per_seed[0]["n_points"],
            "rrfit_deltas": deltas, "rrfit_worst": worst, "rrfit_best": min(deltas),
            "rrfit_times": times, "rrfit_median_time": med_t,
            "rrfit_params_seed1": per_seed[0]["params"],
            "rrfit_delta_recheck_rel": recheck,
            "rrfit_10x_delta": d10,
            "rrfit_10x_candidates": fit10["candidates"] if fit10 else None,
            "peer": peer, "reference": ref,
            "seeds_pass": int(sum(seed_pass)), "seeds": len(deltas),
            "pass": bool(seed_pass) and all(seed_pass),
            "excess": (worst / ref - 1.0) if ref else None,
            "ratio": (peer["time_s"] / med_t) if peer else None,
        }
        row["class"] = "out-of-plane all" if s.suite == "hemisphere" else fit_class(row)
        tag = f"{s.name}:{ch}"
        self.log(f"  {tag:38s} {label:>8s}  peer {fmt_d(peer['delta'] if peer else None)} "
                 f"({fmt_t(peer['time_s'] if peer else None)} s)  rrfit worst {fmt_d(worst)} "
                 f"10x {fmt_d(d10)}  med {med_t:.3f} s  "
                 f"{'pass' if row['pass'] else 'FAIL'} {row['seeds_pass']}/{len(deltas)}")
        return row


def fit_model(pts, ch, fit0):
    """The numpy model of one rrfit fit: the rows of its incident angles (`pts` a dict of
    Points by channel for the joint fit) and those rows (all channels' together)."""
    key = fit_key(fit0["theta_i_deg"])
    if ch != JOINT:
        sub = pts.select(np.isin(np.round(pts.ti, 9), key))
        return Model(sub.ti, sub.ts, sub.ps, ch, ln_x=np.log(sub.x)), sub
    subs = {c: p.select(np.isin(np.round(p.ti, 9), key)) for c, p in pts.items()}
    model = JointModel([Model(q.ti, q.ts, q.ps, c, ln_x=np.log(q.x), convention="mueller")
                        for c, q in subs.items()])
    cat = [np.concatenate([getattr(q, f) for q in subs.values()]) for f in ("ti", "ts", "ps", "x")]
    return model, Points(*cat)


CLASSES = ("per-angle", "all", "joint", "out-of-plane all")


def fit_class(row):
    """Fit class of issue 17: per-angle, 'all', joint (ss+pp, per-angle and 'all'; in-plane
    suite) or out-of-plane 'all' (hemisphere suite). Results written before the class was
    recorded are in-plane."""
    if "class" in row:
        return row["class"]
    if row["channel"] == JOINT:
        return "joint"
    return "all" if row["label"] == "all" else "per-angle"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 1 data set, 2 synthetic scenes, 3 seeds")
    ap.add_argument("--seeds", type=int, default=None,
                    help="rrfit seeds 1..N (default 10; 3 with --quick)")
    ap.add_argument("--rrfit", default=os.path.join(REPO, "target", "release", "rrfit"),
                    help="rrfit binary (default target/release/rrfit)")
    ap.add_argument("--backend", default=None, choices=("auto", "gpu", "cpu"),
                    help="pass --backend to rrfit (default: rrfit's default, auto)")
    ap.add_argument("--out", default=None, help="write all results here (JSON, atomically)")
    ap.add_argument("--scenes", default=None,
                    help="comma-separated scene names to run (default: all; see --list)")
    ap.add_argument("--list", action="store_true", help="list the scenes and exit")
    ap.add_argument("--suite", default="inplane", choices=("inplane", "hemisphere", "all"),
                    help="inplane (default: bundled in-plane data and synthetic scenes), "
                         "hemisphere (the 'all' fits of examples/data/nist_ptfe_hemisphere.csv, "
                         "5 channels x 4 wavelengths, mostly out of plane) or all (both)")
    ap.add_argument("--channels", default=None,
                    help="comma-separated channels to run of each scene (default: the scene's)")
    ap.add_argument("--no-10x", dest="ten_x", action="store_false",
                    help="skip the rrfit run with 10x the candidates")
    ap.add_argument("--candidates", type=int, default=None,
                    help="rrfit's candidates per fit for the 10x run, which uses 10 times this "
                         "(default: the default of `rrfit fit`, read from its --help)")
    ap.add_argument("--peer-starts", type=int, default=None,
                    help="random starts of the peer per fit (default 100; 30 with --quick)")
    ap.add_argument("--peer-seed", type=int, default=1, help="base seed of the peer's starts")
    ap.add_argument("--peer-jac", default="analytic", choices=("analytic", "2-point"),
                    help="peer Jacobian (default analytic; 2-point: SciPy finite differences)")
    ap.add_argument("--peer-x-scale", default="1", choices=("1", "jac"),
                    help="least_squares x_scale (default 1, SciPy's default; 'jac': Jacobian columns)")
    ap.add_argument("--peer-max-time", type=float, default=None,
                    help="cap on the peer's time per fit in seconds (fewer starts; reported)")
    ap.add_argument("--peer-per-angle", default="all", choices=("all", "none"),
                    help="run the peer on per-angle fits too (default) or on 'all' fits only")
    ap.add_argument("--workdir", default=None,
                    help="folder for synthetic CSVs and rrfit JSON (default: a temporary one)")
    ap.add_argument("--summarize", metavar="RESULTS.json", default=None, nargs="+",
                    help="print the table and summary of earlier runs' --out files (several: "
                         "their fits together) and exit")
    args = ap.parse_args()
    if args.summarize:
        results = merge_results(args.summarize)
        print_table(results["fits"])
        summarize(results["fits"], results, results.get("quick", False), None)
        return 0

    seeds = args.seeds if args.seeds is not None else (3 if args.quick else 10)
    starts = args.peer_starts if args.peer_starts is not None else 100
    x_scale = "jac" if args.peer_x_scale == "jac" else 1.0

    scenes = list(DATA_SCENES)
    synth_scenes = []
    for name, p, angles, note in SYNTH_SETS:
        synth_scenes.append(Scene(name, "", ("ss", "pp", JOINT),
                                  synth={"params": p, "theta_i": angles}, note=note))
    scenes += synth_scenes
    scenes += HEMI_SCENES
    if args.list:
        for s in scenes:
            extra = (f"synthetic {params_arg(s.synth['params'])} theta_i {s.synth['theta_i']}"
                     f" ({s.note})" if s.synth else s.file)
            if s.suite == "hemisphere":
                extra += (f" (--suite hemisphere: {s.material} {s.wavelength} um, "
                          f"{', '.join(s.channels)}, {s.note})")
            print(f"{s.name:32s} {extra}")
        return 0
    if args.scenes:
        want = [w.strip() for w in args.scenes.split(",") if w.strip()]
        unknown = [w for w in want if w not in {s.name for s in scenes}]
        if unknown:
            raise SystemExit(f"unknown scene(s): {', '.join(unknown)} (see --list)")
        scenes = [s for s in scenes if s.name in want]
    else:
        if args.suite != "all":
            scenes = [s for s in scenes if s.suite == args.suite]
        if args.quick:
            scenes = [s for s in scenes if s.name in QUICK_DATA + QUICK_SYNTH + QUICK_HEMI]
    channels = None
    if args.channels:
        channels = [c.strip() for c in args.channels.split(",") if c.strip()]
        bad = [c for c in channels if c not in CHANNELS + (JOINT,)]
        if bad:
            raise SystemExit(f"unknown channel(s): {', '.join(bad)} "
                             f"(expected {', '.join(CHANNELS + (JOINT,))})")

    rr_path = os.path.abspath(args.rrfit)
    if not os.access(rr_path, os.X_OK):
        raise SystemExit(f"rrfit binary not found at {rr_path}: run `cargo build --release`")
    env = dict(os.environ)
    if not env.get("XDG_RUNTIME_DIR"):
        xdg = "/tmp/xdg"
        os.makedirs(xdg, mode=0o700, exist_ok=True)
        os.chmod(xdg, 0o700)
        env["XDG_RUNTIME_DIR"] = xdg
    rr = Rrfit(rr_path, args.backend, env)

    tmp_owner = None
    if args.workdir:
        work = os.path.abspath(args.workdir)
        os.makedirs(work, exist_ok=True)
    else:
        tmp_owner = tempfile.TemporaryDirectory(prefix="rrfit_bench_")
        work = tmp_owner.name

    def log(msg):
        print(msg, flush=True)

    version = rr.run(["--version"]).strip()
    if args.candidates is None:
        m = re.search(r"--candidates <CANDIDATES>.*?\[default: (\d+)\]",
                      rr.run(["fit", "--help"]), re.S)
        if not m:
            raise SystemExit("compare_scipy: cannot read the default of --candidates from "
                             "`rrfit fit --help`; pass --candidates")
        args.candidates = int(m.group(1))
    log(f"compare_scipy: {version} ({rr_path}), Python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, {os.cpu_count()} CPUs")
    log(f"rrfit: seeds 1..{seeds}, default candidates/top-k"
        + (f"; reference run with --candidates {10 * args.candidates} (10x; rrfit rounds up to "
           f"a power of two)" if args.ten_x else "; no 10x run")
        + (f"; --backend {args.backend}" if args.backend else ""))
    log(f"peer: scipy least_squares(method='trf', bounds=Table 2, x_scale={args.peer_x_scale!r}, "
        f"jac={args.peer_jac!r}, default tolerances) from {starts} seeded uniform starts, "
        f"best by delta; single process, OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS')}"
        + (f"; capped at {args.peer_max_time:g} s per fit" if args.peer_max_time else "")
        + ("; 'all' fits only" if args.peer_per_angle == "none" else ""))

    # Synthesize.
    for s in scenes:
        if s.synth:
            s.file = os.path.join(work, f"{s.name}.csv")
            rr.run(["synth", "--params", params_arg(s.synth["params"]), "--theta-i",
                    s.synth["theta_i"], "--theta-s", SYNTH_THETA_S, "--channels", "ss,pp",
                    "--noise", repr(SYNTH_NOISE), "--floor", repr(SYNTH_FLOOR), "--seed", "1",
                    "--material", s.name, "--out", s.file])

    # Checks before timing.
    inplane = [s for s in scenes if s.suite == "inplane"]
    hemi = [s for s in scenes if s.suite == "hemisphere"]
    model_check = None
    if inplane:
        first = (inplane[0].file if os.path.isabs(inplane[0].file)
                 else os.path.join(REPO, inplane[0].file))
        model_check = check_model(rr, first, log, conventions=("thesis", "mueller"))
        check_jacobian(first, log)
    hemi_check = None
    if hemi:
        geo = write_hemisphere_geometry(os.path.join(REPO, HEMI_FILE),
                                        os.path.join(work, "hemisphere_geometry.csv"))
        hemi_check = {"f_max_rel": check_model(rr, geo, log, CHANNELS),
                      "q_max_rel": check_q_factors(rr, geo, log),
                      "jacobian_max_scaled": check_jacobian(geo, log, CHANNELS)}

    results = {
        "rrfit": version, "rrfit_path": rr_path, "rrfit_sha256": sha256_file(rr_path), "python": platform.python_version(),
        "numpy": np.__version__, "scipy": scipy.__version__, "cpus": os.cpu_count(),
        "seeds": seeds, "candidates": args.candidates,
        "candidates_10x": 10 * args.candidates if args.ten_x else None,
        "peer": {"starts": starts, "jac": args.peer_jac, "x_scale": args.peer_x_scale,
                 "max_time": args.peer_max_time, "per_angle": args.peer_per_angle,
                 "seed": args.peer_seed},
        "quick": args.quick, "model_check_max_rel": model_check, "pass_factor": PASS_FACTOR,
        "speed_target": SPEED_TARGET, "fits": [],
    }
    if hemi:
        results["suite"] = args.suite
        results["hemisphere_check"] = hemi_check
    bench = Bench(rr, work, seeds, starts, x_scale, args, log)
    rows = []
    t_start = time.perf_counter()
    for s in scenes:
        path = s.file if os.path.isabs(s.file) else os.path.join(REPO, s.file)
        for ch in s.channels:
            if channels is not None and ch not in channels:
                continue
            pts = ({c: load_channel(path, c, s.material, s.wavelength) for c in ch.split("+")}
                   if ch == JOINT else load_channel(path, ch, s.material, s.wavelength))
            run = bench.interleaved if s.mode == "all" else bench.sequential
            for row in run(s, ch, pts):
                rows.append(row)
                results["fits"].append(row)
            results["elapsed_s"] = time.perf_counter() - t_start
            if args.out:
                write_json_atomic(args.out, results)

    print_table(rows)
    summarize(rows, results, args.quick, args.out)
    if tmp_owner is not None:
        tmp_owner.cleanup()
    return 0


def merge_results(paths):
    """The results of one or more --out files, fits concatenated; the settings are the first
    file's, and a file whose binary, seeds or peer settings differ is named on stderr."""
    with open(paths[0]) as fh:
        results = json.load(fh)
    for p in paths[1:]:
        with open(p) as fh:
            other = json.load(fh)
        for k in ("rrfit_sha256", "seeds", "candidates", "peer"):
            if other.get(k) != results.get(k):
                print(f"note: {p} differs from {paths[0]} in {k}: {other.get(k)!r} vs "
                      f"{results.get(k)!r}", file=sys.stderr)
        results["fits"] += other["fits"]
    return results


def print_table(rows):
    print()
    cw = max([2] + [len(r["channel"]) for r in rows])
    hdr = (f"{'scene':30s} {'ch':{cw}s} {'fit':>6s} {'peer':>9s} {'rrfit':>9s} {'rrfit10x':>9s} "
           f"{'pass':>6s} {'peer_s':>8s} {'rrfit_s':>8s} {'ratio':>7s}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        p = r["peer"]
        ok = "yes" if r["pass"] else f"NO {r['seeds_pass']}/{r['seeds']}"
        ratio = f"{r['ratio']:.1f}" if r["ratio"] else "-"
        print(f"{r['scene']:30s} {r['channel']:{cw}s} {r['label']:>6s} "
              f"{fmt_d(p['delta'] if p else None):>9s} {fmt_d(r['rrfit_worst']):>9s} "
              f"{fmt_d(r['rrfit_10x_delta']):>9s} {ok:>6s} "
              f"{fmt_t(p['time_s'] if p else None):>8s} {r['rrfit_median_time']:8.3f} {ratio:>7s}")


def class_summary(rows):
    """Pass counts and time ratios per fit class (issue 17 asks for each class's median)."""
    out = []
    for c in CLASSES:
        rs = [r for r in rows if fit_class(r) == c]
        if not rs:
            continue
        ratios = [r["ratio"] for r in rs if r["ratio"]]
        peer_t = [r["peer"]["time_s"] for r in rs if r["peer"]]
        out.append({
            "class": c, "fits": len(rs), "fits_pass": sum(r["pass"] for r in rs),
            "seeds": "/".join(str(n) for n in sorted({r["seeds"] for r in rs})),
            "fit_seeds": sum(r["seeds"] for r in rs),
            "fit_seeds_pass": sum(r["seeds_pass"] for r in rs),
            "median_ratio": statistics.median(ratios) if ratios else None,
            "min_ratio": min(ratios) if ratios else None,
            "max_ratio": max(ratios) if ratios else None,
            "median_rrfit_s": statistics.median(t for r in rs for t in r["rrfit_times"]),
            "median_peer_s": statistics.median(peer_t) if peer_t else None,
        })
    return out


def summarize(rows, results, quick, out):
    seeds = results["seeds"]
    starts = results["peer"]["starts"]
    n = len(rows)
    npass = sum(r["pass"] for r in rows)
    ratios = [r["ratio"] for r in rows if r["ratio"]]
    med_ratio = statistics.median(ratios) if ratios else None
    seed_total = sum(r["seeds"] for r in rows)
    seed_pass = sum(r["seeds_pass"] for r in rows)
    peer_better = [r for r in rows if r["peer"] and r["rrfit_worst"] > PASS_FACTOR * r["peer"]["delta"]]
    ten_better = [r for r in rows if r["rrfit_10x_delta"] is not None
                  and r["rrfit_worst"] > PASS_FACTOR * r["rrfit_10x_delta"]]
    rrfit_better = [r for r in rows if r["peer"] and r["peer"]["delta"] > PASS_FACTOR * r["rrfit_worst"]]
    recheck = max((r["rrfit_delta_recheck_rel"] for r in rows), default=0.0)
    all_t = [t for r in rows for t in r["rrfit_times"]]
    peer_t = [r["peer"]["time_s"] for r in rows if r["peer"]]
    capped = [r for r in rows if r["peer"] and r["peer"]["starts"] < starts]
    acc_ok = npass == n
    speed_ok = med_ratio is not None and med_ratio >= SPEED_TARGET
    print()
    print("Summary")
    print(f"  fits: {n} ({len({(r['scene'], r['channel']) for r in rows})} scene-channels), "
          f"rrfit seeds 1..{seeds}, peer {starts} starts"
          + (f" (capped: {len(capped)} fits ran fewer)" if capped else ""))
    print(f"  accuracy: {npass}/{n} fits pass for all seeds "
          f"(delta <= {PASS_FACTOR} x min(peer, rrfit 10x)); {seed_pass}/{seed_total} fit-seeds pass")
    print(f"  fits where rrfit's worst seed is > 0.1 % above the peer: {len(peer_better)}; "
          f"above rrfit 10x: {len(ten_better)}; fits where the peer is > 0.1 % above rrfit's "
          f"worst: {len(rrfit_better)}")
    if any(not r["pass"] for r in rows):
        worst = sorted((r for r in rows if not r["pass"]), key=lambda r: -(r["excess"] or 0))
        print("  failing fits (rrfit worst / reference - 1): " + ", ".join(
            f"{r['scene']}:{r['channel']}:{r['label']} +{100 * r['excess']:.2f}% "
            f"({r['seeds_pass']}/{r['seeds']} seeds)" for r in worst))
    # Stricter, informational: the best delta anyone reached on the fit (peer, 10x, any seed).
    best_known = []
    for r in rows:
        cands = [d for d in [r["peer"]["delta"] if r["peer"] else None, r["rrfit_10x_delta"]]
                 + r["rrfit_deltas"] if d is not None]
        b = min(cands)
        if r["rrfit_worst"] > PASS_FACTOR * b:
            best_known.append((r, b))
    print(f"  against the best delta reached by anyone (peer, 10x or any rrfit seed): "
          f"{len(best_known)} fits have a seed > 0.1 % above it"
          + (": " + ", ".join(
              f"{r['scene']}:{r['channel']}:{r['label']} +{100 * (r['rrfit_worst'] / b - 1):.2f}% "
              f"({sum(d <= PASS_FACTOR * b for d in r['rrfit_deltas'])}/{r['seeds']} seeds within)"
              for r, b in sorted(best_known, key=lambda x: -x[0]["rrfit_worst"] / x[1]))
             if best_known else ""))
    if med_ratio is not None:
        print(f"  time: median peer/rrfit ratio {med_ratio:.1f} (target >= {SPEED_TARGET:g}); "
              f"median rrfit time per fit {statistics.median(all_t):.3f} s, "
              f"median peer time per fit {statistics.median(peer_t):.3f} s")
    classes = class_summary(rows)
    for c in classes:
        ns = c["seeds"]
        print(f"  class {c['class']}: {c['fits']} fits, {c['fits_pass']}/{c['fits']} pass at "
              f"{ns}/{ns} seeds ({c['fit_seeds_pass']}/{c['fit_seeds']} fit-seeds); "
              + (f"median ratio {c['median_ratio']:.1f} (range {c['min_ratio']:.1f}-"
                 f"{c['max_ratio']:.1f}; median rrfit {c['median_rrfit_s']:.3f} s, peer "
                 f"{c['median_peer_s']:.3f} s)" if c["median_ratio"] is not None else "no peer"))
    print(f"  check: numpy delta at rrfit's parameters agrees with rrfit's reported delta to "
          f"{recheck:.1e} relative (worst fit)")
    verdict = ("PASS" if acc_ok and speed_ok else "FAIL")
    print(f"  verdict: {verdict} (accuracy {'met' if acc_ok else 'NOT met'}: {npass}/{n} fits at "
          f"{seeds}/{seeds} seeds; speed {'met' if speed_ok else 'NOT met'}: median ratio "
          f"{med_ratio:.1f} vs >= {SPEED_TARGET:g})" if med_ratio is not None else
          f"  verdict: {verdict}")
    if quick:
        print(f"  (--quick: {seeds} seeds and a subset of the scenes: a smoke run, not the "
              f"acceptance figures)")
    results.update({"summary": {
        "fits": n, "fits_pass": npass, "fit_seeds": seed_total, "fit_seeds_pass": seed_pass,
        "median_time_ratio": med_ratio, "accuracy_met": acc_ok, "speed_met": speed_ok,
        "verdict": verdict, "peer_better": len(peer_better), "ten_x_better": len(ten_better),
        "rrfit_better_than_peer": len(rrfit_better), "delta_recheck_rel": recheck,
        "classes": classes}})
    if out:
        write_json_atomic(out, results)
        print(f"  results: {out}")


if __name__ == "__main__":
    sys.exit(main())
