# Type stubs of the native module (python/src); the public API is rrfit/__init__.py.
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class Data:
    @staticmethod
    def from_columns(
        material: List[str],
        wavelength_um: npt.NDArray[np.float64],
        polarization: List[str],
        theta_i: npt.NDArray[np.float64],
        theta_s: npt.NDArray[np.float64],
        phi_s: npt.NDArray[np.float64],
        brdf: npt.NDArray[np.float64],
    ) -> Data: ...
    def __len__(self) -> int: ...
    @property
    def source(self) -> str: ...
    @property
    def skipped_note(self) -> Optional[str]: ...
    def materials(self) -> List[str]: ...
    def wavelengths(self) -> List[float]: ...
    def channels(self) -> List[str]: ...
    def columns(self) -> Dict[str, object]: ...
    def to_csv(self) -> str: ...
    def select(
        self,
        *,
        material: Optional[str] = None,
        wavelength: Optional[float] = None,
        channels: List[str] = ...,
        theta_i: Optional[List[float]] = None,
        theta_i_bins: Optional[str] = None,
        truncate_backscatter: bool = False,
    ) -> Scene: ...

class Scene:
    def __len__(self) -> int: ...
    @property
    def label(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def material(self) -> str: ...
    @property
    def wavelength_um(self) -> float: ...
    @property
    def channels(self) -> List[str]: ...
    @property
    def theta_i_deg(self) -> List[float]: ...
    @property
    def groups(self) -> List[str]: ...
    @property
    def grouping_note(self) -> Optional[str]: ...
    def columns(self) -> Dict[str, object]: ...

def load(path: str, *, material: Optional[str] = None, skip_bad: bool = False) -> Data: ...
def planned_fits(
    scene: Scene, *, mode: str = "both", bounds: Optional[str] = None, fix: Optional[str] = None
) -> int: ...
def open_backend(backend: str = "auto") -> str: ...
def fit_scene(
    scene: Scene,
    *,
    model: str = "rr",
    convention: str = "thesis",
    bounds: Optional[str] = None,
    fix: Optional[str] = None,
    mode: str = "both",
    candidates: Optional[int] = None,
    top_k: Optional[int] = None,
    seed: int = 1,
    weights: str = "points",
    backend: str = "auto",
    on_fit: Optional[Callable[[str, float], object]] = None,
) -> str: ...
def evaluate(
    params: str,
    theta_i: npt.NDArray[np.float64],
    theta_s: npt.NDArray[np.float64],
    phi_s: npt.NDArray[np.float64],
    *,
    polarization: str,
    model: str = "rr",
    convention: str = "thesis",
) -> Dict[str, npt.NDArray[np.float64]]: ...
def run_cli(args: List[str]) -> None: ...
def cross_table(
    reports: List[Tuple[str, str]], data: Data, *, convention: Optional[str] = None
) -> Tuple[str, List[str], List[List[str]], List[str]]: ...
