"""Result objects: the fits of a scene, one fit, cross terms and a study.

Each keeps the record it was made from: ``to_dict()`` gives the same data as the CLI's JSON
report (``rrfit fit --json``), number for number.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional

import numpy as np

__all__ = ["Correlation", "FitResult", "FitReport", "CrossTable", "StudyResult"]

#: The six model parameters, in the order of the CLI's tables.
PARAM_NAMES = ("rho_d", "rho_s", "s", "q", "n", "kappa")


@dataclass(frozen=True)
class Correlation:
    """The correlation of two free parameters' estimates."""

    a: str
    b: str
    r: float


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


class FitResult:
    """One fit: an incidence group's (label "30", "10-20") or the 'all' fit of a scene.

    Attributes mirror the JSON record: ``params`` (dict of the six parameters),
    ``log_error`` (delta as defined), ``stderr`` (dict, ``None`` where not identifiable),
    ``correlations``, ``warnings``, ``at_bounds``, ``basin_count``, ``stop_reason``,
    ``iterations``, ``time_s``, ``phase_s`` and ``trace`` (an (N, 2) array of seconds since
    the fit started and the best delta so far).
    """

    def __init__(self, record: Dict[str, Any]) -> None:
        self._record = record
        r = record
        self.label: str = r["label"]
        self.model: Optional[str] = r.get("model")
        self.theta_i_deg: List[float] = list(r["theta_i_deg"])
        self.channels: List[str] = list(r["channels"])
        self.n_points: int = r["n_points"]
        self.params: Dict[str, float] = {k: r["params"][k] for k in PARAM_NAMES}
        self.log_error: float = _number(r["log_error"])
        self.weighted_log_error: Optional[float] = r.get("weighted_log_error")
        self.at_bounds: List[str] = list(r["at_bounds"])
        self.stderr: Dict[str, Optional[float]] = dict(r["stderr"])
        self.stderr_method: str = r["stderr_method"]
        self.correlations: List[Correlation] = [
            Correlation(c["a"], c["b"], c["r"]) for c in r["correlations"]
        ]
        self.warnings: List[str] = list(r["warnings"])
        self.condition_jtj: float = _number(r["condition_jtj"])
        self.basin_count: int = r["basin_count"]
        self.refinements: int = r["refinements"]
        self.candidates: int = r["candidates"]
        self.top_k: int = r["top_k"]
        self.stop_reason: str = r["stop_reason"]
        self.iterations: int = r["iterations"]
        self.search_log_error: float = _number(r["search_log_error"])
        self.time_s: float = r["time_s"]
        self.phase_s: Dict[str, float] = dict(r["phase_s"])
        self.trace: np.ndarray = _pairs(r["trace"])
        self.log_error_by_angle: np.ndarray = _pairs(r["log_error_by_angle"])

    def to_dict(self) -> Dict[str, Any]:
        """The fit's record, as in the CLI's JSON report."""
        return copy.deepcopy(self._record)

    def __repr__(self) -> str:
        p = ", ".join(f"{k}={self.params[k]:.4g}" for k in PARAM_NAMES if k in self.params)
        return f"FitResult({self.label!r}, log_error={self.log_error:.5g}, {p})"


def _number(v: Any) -> float:
    """A JSON number, or the CLI's text for a non-finite one ("NaN", "inf")."""
    return float(v) if v is not None else float("nan")


def _pairs(v: List[Any]) -> np.ndarray:
    a = np.array([[_number(x), _number(y)] for x, y in v], dtype=np.float64)
    return a.reshape(-1, 2)


class FitReport:
    """The fits of one scene (``rrfit.fit``): ``fits`` in the CLI's order, the scene, the
    fits not run (``skipped``), notes and the backend the search ran on."""

    def __init__(self, doc: Dict[str, Any]) -> None:
        self._doc = doc
        self.fits: List[FitResult] = [FitResult(f) for f in doc["fits"]]
        self.scene: Dict[str, Any] = doc["scene"]
        self.skipped: List[Dict[str, Any]] = doc["skipped"]
        self.notes: List[str] = doc["notes"]
        #: Where the search ran: {"search", "device", "why"} (a study's reports have
        #: ``search_on`` instead).
        self.backend: Dict[str, str] = doc.get("backend") or {"search": doc.get("search_on", "")}
        self.setup_s: float = doc["setup_s"]

    def __getitem__(self, label: str) -> FitResult:
        """The fit labelled ``label`` ("all", "30", "10-20")."""
        for f in self.fits:
            if f.label == label:
                return f
        labels = ", ".join(repr(f.label) for f in self.fits)
        raise KeyError(f"no fit labelled {label!r}; the fits are {labels}")

    def __iter__(self) -> Iterator[FitResult]:
        return iter(self.fits)

    def __len__(self) -> int:
        return len(self.fits)

    def to_dict(self) -> Dict[str, Any]:
        """The report, as ``rrfit fit --json`` writes it."""
        return copy.deepcopy(self._doc)

    def to_pandas(self):
        """One row per fit: label, points, the parameters, their standard errors, delta."""
        rows = []
        for f in self.fits:
            row: Dict[str, Any] = {"label": f.label, "n_points": f.n_points}
            row.update(f.params)
            row.update({f"stderr_{k}": v for k, v in f.stderr.items()})
            row.update(log_error=f.log_error, basin_count=f.basin_count)
            rows.append(row)
        return _pandas().DataFrame(rows).set_index("label")

    def __repr__(self) -> str:
        s = self.scene
        return (
            f"FitReport({s['material']!r}, {s['wavelength_um']} um, "
            f"{'+'.join(s['channels'])}: {len(self.fits)} fits on {self.backend['search']})"
        )


@dataclass(frozen=True)
class CrossTable:
    """Cross terms in the thesis' layout (``rrfit cross``): cells as the CLI prints them."""

    title: str
    header: List[str]
    rows: List[List[str]]
    notes: List[str]

    def to_pandas(self):
        return _pandas().DataFrame(self.rows, columns=self.header)

    def __str__(self) -> str:
        widths = [max(len(r[i]) for r in [self.header, *self.rows]) for i in range(len(self.header))]
        lines = [self.title]
        for r in [self.header, *self.rows]:
            cells = [c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))]
            lines.append("  ".join(cells).rstrip())
        lines += [f"  {n}" for n in self.notes]
        return "\n".join(lines)


class StudyResult:
    """A study (``rrfit study``): its folder, and its report.json as ``to_dict()``."""

    def __init__(self, out: Path, doc: Dict[str, Any]) -> None:
        self.out = out
        self._doc = doc
        self.complete: bool = doc["complete"]
        self.failures: List[Dict[str, Any]] = doc["failures"]
        self.report_md: Path = out / "report.md"

    def reports(self) -> List[FitReport]:
        """The fit report of each unit of the study (a scene's fits by one model)."""
        return [FitReport(d) for d in _fit_docs(self._doc["scenes"])]

    def to_dict(self) -> Dict[str, Any]:
        return copy.deepcopy(self._doc)

    def __repr__(self) -> str:
        n = self._doc["time"]["n_fits"]
        return f"StudyResult({str(self.out)!r}: {n} fits, complete={self.complete})"


def _fit_docs(node: Any) -> Iterator[Dict[str, Any]]:
    """Every fit report (a dict with "fits" and "scene") inside ``node``."""
    if isinstance(node, dict):
        if "fits" in node and "scene" in node:
            yield node
            return
        for v in node.values():
            yield from _fit_docs(v)
    elif isinstance(node, list):
        for v in node:
            yield from _fit_docs(v)
