"""Type stubs of the auvnav package (the extension auvnav._auvnav and its Python face)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Config = Union[str, "PathLike[str]", Mapping[str, Any]]
Vec3 = Union[Sequence[float], npt.NDArray[np.float64]]
Mat = Union[Sequence[Sequence[float]], npt.NDArray[np.float64]]
# A numpy structured array, or a pandas DataFrame when pandas is installed.
Table = Any

def table(columns: Mapping[str, Any], index: Any = ...) -> Table:
    """A column dict as a DataFrame (pandas installed) or a numpy structured array."""

def structured(columns: Mapping[str, Any]) -> np.ndarray:
    """A column dict as a numpy structured array."""

class Navigator:
    """The streaming navigation engine (see the package docs for the configuration)."""

    def __init__(self, config: Config, t0: Optional[float] = ...) -> None: ...
    def imu(self, t: float, dt: float, dtheta: Vec3, dv: Vec3) -> None:
        """One IMU sample: end time t (s), own interval dt (s), Δθ (rad), Δv (m/s), body right/forward/up."""
    def dvl(self, t: float, v: Optional[Vec3] = ..., cov: Optional[Mat] = ...) -> None:
        """DVL bottom-track velocity (m/s, body frame); v=None: no bottom lock; cov 3×3 (m/s)²."""
    def depth(self, t: float, d: float, sigma: Optional[float] = ...) -> None:
        """Depth (m, positive down) with 1σ (m; default the configuration's)."""
    def fix(self, t: float, lat_deg: float, lon_deg: float, cov: Mat, lever_arm: Optional[Vec3] = ...) -> None:
        """Position fix: degrees, 2×2 covariance of (north, east) m², antenna lever arm (m, body)."""
    def tick(self, t: float) -> None:
        """A filter epoch without a measurement."""
    def flush(self) -> None:
        """Mechanize the IMU sample still waiting for its pair."""
    def solution(self) -> Optional[Dict[str, Any]]:
        """time_s, lat_deg, lon_deg, east_m, north_m, depth_m, v_east_mps, v_north_mps, v_up_mps,
        heading_deg, pitch_deg, roll_deg, sigma_* (track.csv names), sigma_tilt_deg, c_bn,
        covariance, state_names, gyro_drift_radps, accel_bias_mps2, dvl_offset_mps,
        drift_angle_rad, scale_factor; None before the navigation starts."""
    def records(self) -> Table:
        """Update records since the last call: aid, time_s, t_state_s, lag_s, status, nis, innovation_1, innovation_2."""
    def counts(self) -> Dict[str, int]:
        """Events by aid and outcome."""
    def run(
        self,
        imu: npt.ArrayLike,
        dvl: Optional[npt.ArrayLike] = ...,
        depth: Optional[npt.ArrayLike] = ...,
        fix: Optional[npt.ArrayLike] = ...,
        dvl_cov: Optional[npt.ArrayLike] = ...,
        fix_lever_arm: Optional[Vec3] = ...,
    ) -> Dict[str, Any]:
        """Batch: imu (N,8), dvl (M,4), depth (K,2|3), fix (F,6); returns track, records, solution, counts."""
    @property
    def is_aligned(self) -> bool: ...
    @property
    def time(self) -> Optional[float]: ...
    @property
    def pending(self) -> int: ...

class Pd0(Dict[str, Any]):
    """ensembles, gga, vtg (tables), config, accounting (dicts), columns (raw column dicts),
    dataset (xarray.Dataset or None)."""

def read_pd0(path: Union[str, "PathLike[str]"], dataset: bool = ..., scan_limit: Optional[str] = ...) -> Pd0:
    """Decode a Teledyne RDI PD0 file."""

class Outcome(Dict[str, Any]):
    """A job's summary.json (the dict), its tables and its other files."""

    tables: Dict[str, Table]
    files: Dict[str, str]

def paper(**options: Any) -> Outcome:
    """auvnav paper (options as the command's; tables position_error, diagnostics)."""

def simulate(scenario: Config, **options: Any) -> Outcome:
    """auvnav simulate: a scenario path, TOML text or dict; runs, seed, filter, jacobians, monitor."""

def compare(**options: Any) -> Outcome:
    """auvnav compare."""

def identify(**options: Any) -> Outcome:
    """auvnav identify."""

def process(config: Union[str, "PathLike[str]"]) -> Outcome:
    """auvnav process logs CONFIG.toml (tables: track)."""

def process_pd0(path: Union[str, "PathLike[str]"], **options: Any) -> Outcome:
    """auvnav process pd0 FILE (dr, max_speed, max_gap, scan_limit; tables: track, gps_error)."""

def process_waterlinked(path: Union[str, "PathLike[str]"], **options: Any) -> Outcome:
    """auvnav process waterlinked --file FILE (dr, max_attitude_age, max_gap, scan_limit; tables: track)."""
