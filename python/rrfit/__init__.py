"""rrfit from Python: fit polarimetric microfacet BRDF models with the Rayleigh-Rice
polarization factor to measured reflectance data.

The same crate as the ``rrfit`` command runs underneath: the GPU search (or its CPU twin),
the Levenberg-Marquardt refinement and the reports, with the same defaults and results.

>>> import rrfit
>>> data = rrfit.load("examples/data/glossy_paint_rr_abc.csv")
>>> report = rrfit.fit(data, polarization="pp", seed=1)
>>> report["all"].params["n"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from ._runtime import ensure_runtime_dir

ensure_runtime_dir()

from . import _rrfit  # noqa: E402  (after the runtime directory is set for Mesa)
from ._errors import DataError, GpuError, InputError, RrfitError  # noqa: E402
from ._results import (  # noqa: E402
    PARAM_NAMES,
    Correlation,
    CrossTable,
    FitReport,
    FitResult,
    StudyResult,
)

__version__: str = _rrfit.__version__
__all__ = [
    "Correlation",
    "CrossTable",
    "Data",
    "DataError",
    "FitReport",
    "FitResult",
    "GpuError",
    "InputError",
    "RrfitError",
    "Scene",
    "StudyResult",
    "cross",
    "evaluate",
    "fit",
    "load",
    "open_backend",
    "study",
    "synth",
]

PathLike = Union[str, "os.PathLike[str]"]
#: The columns of rrfit's data layout, in order.
COLUMNS = ("material", "wavelength_um", "polarization", "theta_i_deg", "theta_s_deg",
           "phi_s_deg", "brdf")


def _floats(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 array, or InputError naming the argument."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name}: expected numbers (an array, a list or a number): {e}") from None
    return a


def _labels(name: str, value: Any, n: int) -> List[str]:
    """One str per row: a str repeated, or a sequence of n str."""
    if isinstance(value, str):
        return [value] * n
    items = list(np.asarray(value, dtype=object).ravel())
    if len(items) != n:
        raise InputError(f"{name}: {len(items)} values for {n} rows")
    if not all(isinstance(v, str) for v in items):
        raise InputError(f"{name}: expected str values such as 'pp'")
    return items


class Data:
    """A validated data set: every row of a file (either layout) or of columns.

    ``to_pandas()`` and ``to_numpy()`` give its rows; ``select()`` a scene to fit.
    """

    def __init__(self, native: "_rrfit.Data") -> None:
        self._native = native

    @classmethod
    def from_columns(
        cls,
        *,
        material: Union[str, Sequence[str]],
        wavelength_um: Any,
        polarization: Union[str, Sequence[str]],
        theta_i_deg: Any,
        theta_s_deg: Any,
        phi_s_deg: Any,
        brdf: Any,
    ) -> "Data":
        """Data from columns (numbers broadcast against each other), validated as a file's
        rows are: a :class:`DataError` names the row (from 0) and the column."""
        names = ("wavelength_um", "theta_i_deg", "theta_s_deg", "phi_s_deg", "brdf")
        values = (wavelength_um, theta_i_deg, theta_s_deg, phi_s_deg, brdf)
        arrays = [_floats(k, v) for k, v in zip(names, values)]
        try:
            arrays = [a.ravel() for a in np.broadcast_arrays(*arrays)]
        except ValueError:
            shapes = ", ".join(f"{k} {a.shape}" for k, a in zip(names, arrays))
            raise InputError(f"the columns do not broadcast to one shape: {shapes}") from None
        n = arrays[0].size
        wl, ti, ts, ps, b = (np.ascontiguousarray(a) for a in arrays)
        native = _rrfit.Data.from_columns(
            _labels("material", material, n), wl, _labels("polarization", polarization, n),
            ti, ts, ps, b,
        )
        return cls(native)

    @classmethod
    def from_frame(cls, frame: Any) -> "Data":
        """Data from a pandas DataFrame (or a dict of columns) with rrfit's column names."""
        missing = [c for c in COLUMNS if c not in frame]
        if missing:
            raise InputError(
                f"missing column(s) {', '.join(missing)}; the columns are {', '.join(COLUMNS)}"
            )
        return cls.from_columns(**{c: _column(frame[c]) for c in COLUMNS})

    def __len__(self) -> int:
        return len(self._native)

    @property
    def source(self) -> str:
        """The path as given to :func:`load`, or "<arrays>"."""
        return self._native.source

    @property
    def skipped_note(self) -> Optional[str]:
        """A line on the rows of a Mueller file skipped with ``skip_bad``, if any."""
        return self._native.skipped_note

    def materials(self) -> List[str]:
        return self._native.materials()

    def wavelengths(self) -> List[float]:
        return self._native.wavelengths()

    def channels(self) -> List[str]:
        return self._native.channels()

    def to_numpy(self) -> Dict[str, np.ndarray]:
        """The rows as arrays: float64 for numbers, object (str) for labels, and ``line``
        (int) the row's line in its file."""
        cols = self._native.columns()
        for k in ("material", "polarization"):
            cols[k] = np.array(cols[k], dtype=object)
        return cols

    def to_pandas(self):
        """The rows as a pandas DataFrame with rrfit's columns (and ``line``)."""
        from ._results import _pandas

        return _pandas().DataFrame(self.to_numpy())

    def to_csv(self, path: Optional[PathLike] = None) -> str:
        """The data in rrfit's CSV layout; written to ``path`` atomically if given."""
        text = self._native.to_csv()
        if path is not None:
            _write_atomic(Path(path), text)
        return text

    def select(
        self,
        polarization: Optional[str] = None,
        *,
        channels: Optional[Sequence[str]] = None,
        material: Optional[str] = None,
        wavelength: Optional[float] = None,
        theta_i: Optional[Sequence[float]] = None,
        theta_i_bins: Union[None, float, str, Sequence[float]] = None,
        truncate_backscatter: bool = False,
    ) -> "Scene":
        """One scene, as ``rrfit fit`` selects it: a channel (``polarization``) or several
        (``channels``, a joint scene); material and wavelength may be left out when the data
        hold one; ``theta_i`` keeps the incidence groups holding these angles;
        ``theta_i_bins`` groups scattered incidences (a width, or edges)."""
        if polarization is not None and channels is not None:
            raise InputError("channels (a joint fit) and polarization exclude each other")
        chans = [polarization] if polarization is not None else list(channels or [])
        native = self._native.select(
            material=material,
            wavelength=None if wavelength is None else float(wavelength),
            channels=chans,
            theta_i=None if theta_i is None else [float(t) for t in np.ravel(theta_i)],
            theta_i_bins=_bins_text(theta_i_bins),
            truncate_backscatter=truncate_backscatter,
        )
        return Scene._from_native(native)

    def __repr__(self) -> str:
        return f"Data({self.source!r}: {len(self)} rows, {', '.join(self.materials())})"


def _column(values: Any) -> Any:
    """A frame's column as a numpy array (pandas Series, list or array)."""
    return values.to_numpy() if hasattr(values, "to_numpy") else values


def _bins_text(bins: Union[None, float, str, Sequence[float]]) -> Optional[str]:
    if bins is None or isinstance(bins, str):
        return bins
    return ",".join(repr(float(b)) for b in np.ravel(bins))


class Scene:
    """The points of one material, wavelength and channel (or channels, for a joint fit),
    grouped by incident angle.

    ``Scene(theta_i, theta_s, phi_s, brdf, polarization="pp", wavelength=0.6328)`` makes
    one from arrays (degrees; numbers broadcast, so ``phi_s=0`` puts every point in plane),
    validated as a file's rows are.
    """

    _native: "_rrfit.Scene"

    def __init__(
        self,
        theta_i: Any,
        theta_s: Any,
        phi_s: Any,
        brdf: Any,
        *,
        polarization: Union[str, Sequence[str]],
        wavelength: float,
        material: str = "sample",
        theta_i_bins: Union[None, float, str, Sequence[float]] = None,
        truncate_backscatter: bool = False,
    ) -> None:
        data = Data.from_columns(
            material=material, wavelength_um=wavelength, polarization=polarization,
            theta_i_deg=theta_i, theta_s_deg=theta_s, phi_s_deg=phi_s, brdf=brdf,
        )
        chans = data.channels()
        self._native = data.select(
            channels=chans, theta_i_bins=theta_i_bins, truncate_backscatter=truncate_backscatter
        )._native

    @classmethod
    def _from_native(cls, native: "_rrfit.Scene") -> "Scene":
        s = cls.__new__(cls)
        s._native = native
        return s

    def __len__(self) -> int:
        return len(self._native)

    @property
    def label(self) -> str:
        return self._native.label

    @property
    def source(self) -> str:
        return self._native.source

    @property
    def material(self) -> str:
        return self._native.material

    @property
    def wavelength_um(self) -> float:
        return self._native.wavelength_um

    @property
    def channels(self) -> List[str]:
        return self._native.channels

    @property
    def theta_i_deg(self) -> List[float]:
        """The distinct incident angles, degrees."""
        return self._native.theta_i_deg

    @property
    def groups(self) -> List[str]:
        """The incidence groups' labels, as the per-group fits are labelled."""
        return self._native.groups

    @property
    def grouping_note(self) -> Optional[str]:
        return self._native.grouping_note

    def to_numpy(self) -> Dict[str, np.ndarray]:
        """The points: theta_i_deg, theta_s_deg, phi_s_deg, brdf, polarization."""
        cols = self._native.columns()
        cols["polarization"] = np.array(cols["polarization"], dtype=object)
        return cols

    def to_pandas(self):
        from ._results import _pandas

        return _pandas().DataFrame(self.to_numpy())

    def __repr__(self) -> str:
        return f"Scene({self.label!r}: {len(self)} points, groups {', '.join(self.groups)})"


def open_backend(backend: str = "auto") -> Dict[str, str]:
    """Opens the backend that ``rrfit.fit(..., backend=backend)`` runs on and says which it is
    (``{"search": "gpu"|"cpu", "device": ..., "why": ...}``). A backend is opened once per
    process, by the first fit on it or by this call: finding the adapter takes tens of
    milliseconds, a GPU's pipelines more; later fits reuse it."""
    return json.loads(_rrfit.open_backend(backend))


def load(path: PathLike, *, material: Optional[str] = None, skip_bad: bool = False) -> Data:
    """Loads a data file in either layout (rrfit's rows or NIST's Mueller matrices, found
    from the header), validating every row; ``material`` labels a Mueller file's rows
    (default: the file's name), ``skip_bad`` skips its non-physical rows."""
    return Data(_rrfit.load(os.fspath(path), material=material, skip_bad=skip_bad))


FitInput = Union[Scene, Data, PathLike, Mapping[str, Any]]


def _scene_of(data: FitInput, select: Dict[str, Any]) -> Scene:
    """The scene to fit: a Scene as it is, else selected from data, a file or a frame."""
    if isinstance(data, Scene):
        given = [k for k, v in select.items() if v not in (None, False)]
        if given:
            raise InputError(
                f"{', '.join(given)} select a scene from data; a Scene is already one"
            )
        return data
    if isinstance(data, (str, os.PathLike)):
        data = load(data)
    elif not isinstance(data, Data):
        data = Data.from_frame(data)
    return data.select(**select)


def _pairs_text(value: Union[None, str, Mapping[str, Any]], kind: str) -> Optional[str]:
    """Bounds {"n": (1, 3)} as "n=1:3", fixed values {"kappa": 0} as "kappa=0"."""
    if value is None or isinstance(value, str):
        return value
    parts = []
    for name, v in value.items():
        if kind == "bounds":
            lo, hi = v
            parts.append(f"{name}={float(lo)!r}:{float(hi)!r}")
        else:
            parts.append(f"{name}={float(v)!r}")
    return ",".join(parts)


Progress = Union[None, bool, Callable[[str, float], Any], Any]


def _progress_callback(progress: Progress, total: Callable[[], int]) -> tuple:
    """(callback for each fit, closer) for a progress option: a callable(label, log_error),
    a tqdm-like bar (``update``), True for a tqdm bar of ``total()`` fits, or None."""
    if progress is None or progress is False:
        return None, lambda: None
    bar = None
    if progress is True:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            raise InputError("progress=True needs tqdm (pip install tqdm); or pass a callable")
        bar = progress = tqdm(total=total(), unit="fit")
    if hasattr(progress, "update"):
        target = progress

        def on_fit(label: str, log_error: float) -> None:
            if hasattr(target, "set_postfix_str"):
                target.set_postfix_str(f"{label} delta {log_error:.4f}")
            target.update(1)

        return on_fit, (bar.close if bar is not None else lambda: None)
    if callable(progress):
        return progress, lambda: None
    raise InputError("progress: expected a callable(label, log_error), a tqdm bar or True")


def fit(
    data: FitInput,
    *,
    polarization: Optional[str] = None,
    channels: Optional[Sequence[str]] = None,
    material: Optional[str] = None,
    wavelength: Optional[float] = None,
    theta_i: Optional[Sequence[float]] = None,
    theta_i_bins: Union[None, float, str, Sequence[float]] = None,
    truncate_backscatter: bool = False,
    mode: str = "both",
    model: str = "rr",
    convention: str = "thesis",
    bounds: Union[None, str, Mapping[str, Sequence[float]]] = None,
    fix: Union[None, str, Mapping[str, float]] = None,
    candidates: Optional[int] = None,
    top_k: Optional[int] = None,
    seed: int = 1,
    weights: str = "points",
    backend: str = "auto",
    progress: Progress = None,
) -> FitReport:
    """Fits a scene as ``rrfit fit`` does with the same options, and returns its report.

    ``data`` is a :class:`Scene`, or :class:`Data`, a file path or a DataFrame to select one
    from (``polarization``, ``channels`` for a joint fit, ``material``, ``wavelength``,
    ``theta_i``, ``theta_i_bins``, ``truncate_backscatter``). ``mode`` is "per-angle", "all" or
    "both"; ``model`` "rr", "classic" or "priest-germer"; ``convention`` "thesis" or
    "mueller"; ``bounds`` e.g. ``{"n": (1, 3)}``; ``fix`` e.g. ``{"kappa": 0}``; ``backend``
    "auto", "gpu" or "cpu". The GIL is released while the fits run; ``progress`` is a
    callable(label, log_error), a tqdm bar, or True for one.
    """
    select = dict(
        polarization=polarization, channels=channels, material=material, wavelength=wavelength,
        theta_i=theta_i, theta_i_bins=theta_i_bins, truncate_backscatter=truncate_backscatter,
    )
    scene = _scene_of(data, select)
    if len(scene.channels) > 1 and convention != "mueller":
        # Joint fits share rho_s and rho_d across channels: only the Mueller-consistent
        # scale makes that meaningful (as `rrfit fit --channels`).
        warnings.warn("a joint fit uses the Mueller-consistent convention", stacklevel=2)
        convention = "mueller"
    b, f = _pairs_text(bounds, "bounds"), _pairs_text(fix, "fix")
    on_fit, close = _progress_callback(
        progress, lambda: _rrfit.planned_fits(scene._native, mode=mode, bounds=b, fix=f)
    )
    try:
        text = _rrfit.fit_scene(
            scene._native, model=model, convention=convention, bounds=b, fix=f, mode=mode,
            candidates=candidates, top_k=top_k, seed=seed, weights=weights, backend=backend,
            on_fit=on_fit,
        )
    finally:
        close()
    return FitReport(json.loads(text))


ParamsLike = Union[FitResult, Mapping[str, float], str]


def _params_text(params: ParamsLike) -> str:
    if isinstance(params, FitResult):
        params = params.params
    if isinstance(params, str):
        return params
    missing = [k for k in PARAM_NAMES if k not in params]
    if missing:
        raise InputError(f"params: missing {', '.join(missing)} (give all of {', '.join(PARAM_NAMES)})")
    return ",".join(f"{k}={float(params[k])!r}" for k in PARAM_NAMES)


def evaluate(
    params: ParamsLike,
    theta_i: Any,
    theta_s: Any,
    phi_s: Any = 0.0,
    *,
    polarization: str,
    model: str = "rr",
    convention: str = "thesis",
) -> Dict[str, np.ndarray]:
    """The model at geometries in degrees (arrays that broadcast), as ``rrfit eval``'s
    columns: the angles, the polarization factors (``q_ss..q_pp`` for rr, ``fresnel_*`` for
    classic, ``t2_*`` for priest-germer), ``d`` and ``f`` (the BRDF of ``polarization``).
    Every array has the broadcast shape. ``params`` is a dict, a FitResult or
    "rho_d=..,rho_s=..,s=..,q=..,n=..,kappa=..".
    """
    angles = [_floats(k, v) for k, v in (("theta_i", theta_i), ("theta_s", theta_s), ("phi_s", phi_s))]
    try:
        b = np.broadcast_arrays(*angles)
    except ValueError:
        shapes = ", ".join(str(a.shape) for a in angles)
        raise InputError(f"theta_i, theta_s and phi_s do not broadcast to one shape: {shapes}") from None
    shape = b[0].shape
    flat = [np.ascontiguousarray(a.ravel()) for a in b]
    cols = _rrfit.evaluate(
        _params_text(params), *flat, polarization=polarization, model=model, convention=convention
    )
    return {k: v.reshape(shape) for k, v in cols.items()}


def _number_text(v: Any) -> str:
    """An option's number as the CLI reads it: integers without a decimal point."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


def _list_text(value: Union[str, float, Iterable[Any]]) -> str:
    if isinstance(value, str):
        return value
    if not isinstance(value, Iterable):
        return _number_text(value)
    return ",".join(v if isinstance(v, str) else _number_text(v) for v in value)


def _flags(options: Mapping[str, Any]) -> List[str]:
    """Keyword options as CLI flags: theta_i=[20, 60] -> --theta-i 20.0,60.0; True -> --flag."""
    args: List[str] = []
    for name, v in options.items():
        if v is None or v is False:
            continue
        flag = "--" + name.replace("_", "-")
        if v is True:
            args.append(flag)
        else:
            args.append(f"{flag}={_list_text(v)}")
    return args


def synth(
    params: ParamsLike,
    *,
    theta_i: Union[str, Iterable[float]] = "20,40,60,80",
    theta_s: Union[None, str, Iterable[float]] = None,
    geometry: str = "inplane",
    theta_i_range: Optional[str] = None,
    channels: Union[str, Iterable[str]] = "ss,pp,unpolarized",
    noise: float = 0.02,
    floor: float = 1e-6,
    seed: int = 1,
    material: str = "synthetic",
    wavelength: float = 1.0,
    convention: str = "thesis",
    model: str = "rr",
    out: Optional[PathLike] = None,
) -> Data:
    """A synthetic data set from the model with seeded log-normal noise, as ``rrfit synth``
    writes it (``out`` keeps the CSV); returns it loaded."""
    opts = dict(
        theta_i=theta_i, theta_s=theta_s, geometry=geometry, theta_i_range=theta_i_range,
        channels=channels, noise=noise, floor=floor, seed=seed, material=material,
        wavelength=wavelength, convention=convention, model=model,
    )
    args = ["synth", "--params", _params_text(params), *_flags(opts)]
    if out is not None:
        _rrfit.run_cli([*args, "--out", os.fspath(out)])
        return load(out)
    with tempfile.TemporaryDirectory(prefix="rrfit-synth-") as d:
        path = Path(d) / "synth.csv"
        _rrfit.run_cli([*args, "--out", str(path)])
        return Data.from_frame(load(path).to_numpy())


ReportLike = Union[FitReport, Mapping[str, Any], PathLike]


def _report_named(r: ReportLike, i: int) -> tuple:
    if isinstance(r, FitReport):
        return f"report {i}", json.dumps(r.to_dict())
    if isinstance(r, Mapping):
        return f"report {i}", json.dumps(r)
    p = Path(r)
    try:
        return str(p), p.read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"cannot read report {p}: {e}") from None


def cross(
    reports: Union[ReportLike, Sequence[ReportLike]],
    data: Union[Data, PathLike],
    *,
    convention: Optional[str] = None,
    skip_bad: bool = False,
) -> CrossTable:
    """Cross terms (``rrfit cross``): the parameters of fit reports (an ss fit, a pp fit...)
    applied to the data of the other channels. A file is loaded with the reports'
    material (for a Mueller file's rows)."""
    if isinstance(reports, (FitReport, Mapping, str, os.PathLike)):
        reports = [reports]
    named = [_report_named(r, i) for i, r in enumerate(reports)]
    if not named:
        raise InputError("no report given")
    if not isinstance(data, Data):
        material = json.loads(named[0][1]).get("scene", {}).get("material")
        data = load(data, material=material, skip_bad=skip_bad)
    title, header, rows, notes = _rrfit.cross_table(named, data._native, convention=convention)
    return CrossTable(title, header, rows, notes)


def study(
    files: Union[PathLike, Sequence[PathLike]],
    *,
    out: PathLike = "rrfit-study",
    channels: Union[None, str, Iterable[str]] = None,
    model: Optional[str] = None,
    models: Union[None, str, Iterable[str]] = None,
    convention: Optional[str] = None,
    bounds: Union[None, str, Mapping[str, Sequence[float]]] = None,
    fix: Union[None, str, Mapping[str, float]] = None,
    truncate_backscatter: Union[None, str, Iterable[str]] = None,
    candidates: Optional[int] = None,
    top_k: Optional[int] = None,
    seed: Optional[int] = None,
    backend: Optional[str] = None,
    material: Optional[str] = None,
    skip_bad: bool = False,
    resume: Optional[PathLike] = None,
) -> StudyResult:
    """Every material, wavelength and channel of the files, with cross terms, comparisons,
    report.md, report.json and figures in ``out`` (``rrfit study``); options left as None
    take the CLI's defaults."""
    if isinstance(files, (str, os.PathLike)):
        files = [files]
    opts = dict(
        channels=channels, model=model, models=models, convention=convention,
        bounds=_pairs_text(bounds, "bounds"), fix=_pairs_text(fix, "fix"),
        truncate_backscatter=truncate_backscatter, candidates=candidates, top_k=top_k,
        seed=seed, backend=backend, material=material, skip_bad=skip_bad,
    )
    args = ["study", *_flags(opts), "--quiet"]
    if resume is not None:
        folder = Path(resume)
        args += ["--resume", str(folder)]
    else:
        folder = Path(out)
        args += ["--out", str(folder)]
    _rrfit.run_cli([*args, "--", *(os.fspath(f) for f in files)])
    doc = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    return StudyResult(folder, doc)


def _write_atomic(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file in the same folder."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
