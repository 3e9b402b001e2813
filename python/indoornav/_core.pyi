"""Typed signatures of the native module ``indoornav._core`` (private; use the ``indoornav`` package)."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import numpy.typing as npt

__version__: str

class IndoornavError(Exception): ...
class ConfigError(IndoornavError): ...

class ReadError(IndoornavError):
    path: str
    line: Optional[int]
    field: Optional[str]
    reason: str

class InputError(IndoornavError): ...
class InsufficientDataError(IndoornavError): ...
class StrategyError(IndoornavError): ...
class ForeignMapError(InputError): ...

def check_site_map(site_map: SiteMap, recording: Recording, config: Optional[Config] = None) -> dict[str, Any]:
    """Whether ``site_map`` can be the map of ``recording``: raises ForeignMapError for another site or floor
    (or none of the log's APs); else ``{map_site, log_site, log_aps, shared_aps, ap_overlap_ratio, warnings}``."""
    ...

def express_in_map_frame(site_map: SiteMap, recording: Recording) -> tuple[Recording, Optional[tuple[float, float]]]:
    """``recording`` with its truth points in ``site_map``'s frame, and the shift (east, north metres) of its
    origin there; ``(recording, None)`` when the frames agree or either is not tied to the globe."""
    ...

def baro_floor_changes(recording: Recording, config: Optional[Config] = None) -> dict[str, Any]:
    """The recording's barometer through the floor-change detector: ``{t_s, altitude_m, changes}``; each change
    ``{start_t_s, end_t_s, confirmed_t_s, altitude_change_m, floors_changed, kind, steps_count}``."""
    ...

def survey_floor_check(site_map: SiteMap, config: Optional[Config] = None) -> list[dict[str, Any]]:
    """Leave-one-walk-out floor classification inside the map's survey: per survey walk ``{walk, floor, scans,
    scan_hits, tracked_hits, walk_floor}`` (its scans against the other walks' RPs; single scans, the floor
    tracker, the whole walk's vote)."""
    ...

def survey_magnetic_check(site_map: SiteMap, config: Optional[Config] = None) -> list[dict[str, Any]]:
    """The map's magnetic error model per floor: each floor's survey walks' profiles matched against the other
    walks' paths there in structure 2's search circle; per floor with enough walks and matches ``{floor,
    sigma_m, median_error_m, over_10m_ratio, matched, tried, walks, search_radius_m, chance_median_error_m,
    beats_chance}``."""
    ...

class Config:
    @staticmethod
    def default() -> Config: ...
    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> Config: ...
    @staticmethod
    def from_file(path: str) -> Config: ...
    def to_toml(self) -> str: ...

def default_config_toml() -> str: ...

F64 = npt.NDArray[np.float64]

class Recording:
    format: str
    path: str
    device: str
    site: str
    floor: str
    start_unix_ns: int
    duration_s: float
    accel_t_s: F64
    accel_mps2: F64
    gyro_t_s: F64
    gyro_rps: F64
    mag_t_s: F64
    mag_ut: F64
    pressure_t_s: F64
    pressure_hpa: F64
    orientation_t_s: F64
    orientation_q_nav_device: F64
    gyro_uncal_t_s: F64
    gyro_uncal_rps: F64
    gyro_uncal_bias_rps: F64
    mag_uncal_t_s: F64
    mag_uncal_ut: F64
    mag_uncal_bias_ut: F64
    truth_t_s: F64
    truth_xy_m: F64
    truth_floor: npt.NDArray[np.int32]
    bssids: list[str]
    ssids: list[str]
    wifi: dict[str, npt.NDArray[Any]]
    ble_ids: list[str]
    ble: dict[str, npt.NDArray[Any]]
    frame: dict[str, Any]
    floor_plan: Optional[dict[str, Any]]
    stats: dict[str, Any]
    def with_gyro_bias(self, bias_rps: tuple[float, float, float]) -> Recording: ...
    def validate(self) -> None: ...

def read_recording(
    path: str, format: Optional[str] = None, strict: bool = True, config: Optional[Config] = None
) -> Recording: ...
def list_logs(path: str) -> list[str]: ...
def write_canonical(rec: Recording, dir: str) -> None: ...

def run_attitude(
    recording: Recording, config: Optional[Config] = None, gyro: str = "calibrated", bias_prior: Optional[str] = None
) -> dict[str, Any]: ...
def attitude_flag_bits() -> dict[str, int]: ...

# Magnetic matching and DTW (indoornav.magnetic wraps these).
def dtw_cost(a: F64, b: F64, band: Optional[int] = None, abandon_above: float = ...) -> float: ...
def dtw_cost_many(query: F64, candidates: list[F64], band: Optional[int] = None) -> F64: ...
def mag_features(mag_ut: F64, up_device: F64) -> F64: ...
def mag_features_from_attitude(mag_ut: F64, q_nav_device: F64) -> F64: ...
def mag_level1_check(b_range_ut: float, b_std_ut: float, config: Optional[Config] = None) -> Optional[str]: ...
def mag_level2_threshold_rule(d_m: float, config: Optional[Config] = None) -> tuple[bool, float, str]: ...
def mag_dr_search_radius_m(cov_xy_m2: list[list[float]], config: Optional[Config] = None) -> float: ...
def mag_outcome_names() -> list[str]: ...
def mag_feature_series(
    recording: Recording, config: Optional[Config] = None, offset_ut: Optional[tuple[float, float, float]] = None
) -> dict[str, Any]: ...
def mag_hard_iron(
    recordings: list[Recording],
    config: Optional[Config] = None,
    t_from_s: Optional[float] = None,
    t_to_s: Optional[float] = None,
    ridge_ratio: float = 0.01,
) -> tuple[tuple[float, float, float], float, int]: ...
def mag_survey_steps(recording: Recording, config: Optional[Config] = None) -> dict[str, F64]: ...
def mag_walk_profiles(
    mag_t_s: F64,
    feat_ut: F64,
    step_t_s: F64,
    step_distance_m: F64,
    step_heading_rad: Optional[F64] = None,
    config: Optional[Config] = None,
) -> list[MeasuredProfile]: ...

class MeasuredProfile:
    @staticmethod
    def from_samples(
        distance_m: F64, features: F64, step_distance_m: F64, config: Optional[Config] = None
    ) -> MeasuredProfile: ...
    @staticmethod
    def from_resampled(
        features: F64, spacing_m: Optional[float] = None, mode: Optional[str] = None, config: Optional[Config] = None
    ) -> MeasuredProfile: ...
    values: F64
    mode: str
    spacing_m: float
    length_m: float
    steps: int
    b_range_ut: float
    b_std_ut: float
    max_gap_m: float
    fault: Optional[str]
    turn_rad: Optional[float]
    end_heading_rad: Optional[float]
    end_distance_m: float
    def __len__(self) -> int: ...

class MagConsistency:
    def __init__(self, config: Optional[Config] = None) -> None: ...
    enabled: bool
    def check(
        self, dr_distance_m: float, dr_x_m: float, dr_y_m: float, fix_x_m: float, fix_y_m: float
    ) -> tuple[bool, int, float, str]: ...
    def reset(self) -> None: ...

class MagneticMap:
    def __init__(self, paths: list[F64], floors: Optional[list[int]] = None, config: Optional[Config] = None) -> None: ...
    @staticmethod
    def from_site_map(site_map: SiteMap, config: Optional[Config] = None) -> MagneticMap: ...
    point_count: int
    segment_count: int
    def set_pruning(self, lower_bounds: bool = True, early_abandoning: bool = True) -> None: ...
    def match_profile(
        self, profile: MeasuredProfile, circle: Optional[tuple[float, float, float]] = None, floor: Optional[int] = None
    ) -> dict[str, Any]: ...

# WiFi positioning and AP localization (indoornav.wifi wraps these).

class RadioMap:
    @staticmethod
    def from_dense(
        xy_m: F64,
        rss_dbm: F64,
        ap_names: Optional[list[str]] = None,
        floor: Optional[npt.NDArray[np.int32]] = None,
        building: Optional[npt.NDArray[np.int32]] = None,
        config: Optional[Config] = None,
    ) -> RadioMap: ...
    @staticmethod
    def from_uji(path: str, config: Optional[Config] = None) -> RadioMap: ...
    @staticmethod
    def from_site_map(site_map: SiteMap, config: Optional[Config] = None) -> RadioMap: ...
    rp_count: int
    ap_count: int
    ap_names: list[str]
    model_count: int
    rp_xy_m: F64
    rp_floor: npt.NDArray[np.int32]
    rp_building: npt.NDArray[np.int32]
    def localize_aps(self, config: Optional[Config] = None) -> dict[str, Any]: ...

class WifiLocator:
    def __init__(self, map: RadioMap, method: str = "wifi", config: Optional[Config] = None) -> None: ...
    method: str
    def locate(
        self,
        t_s: float,
        ap: list[int],
        rss_dbm: list[float],
        links: list[tuple[float, float, float]] = ...,
    ) -> dict[str, Any]: ...
    def reset(self) -> None: ...

def locate_dense(
    map: RadioMap,
    rss_dbm: F64,
    method: str = "wifi",
    config: Optional[Config] = None,
    independent: bool = True,
    t_s: Optional[F64] = None,
) -> dict[str, Any]: ...
def locate_uji(map: RadioMap, path: str, method: str = "wifi", config: Optional[Config] = None) -> dict[str, Any]: ...
def read_uji(path: str) -> dict[str, Any]: ...
def localize_ap(x_m: F64, y_m: F64, rss_dbm: F64, config: Optional[Config] = None) -> dict[str, Any]: ...
def predict_rss_dbm(
    ap: tuple[float, float, float, float], x_m: F64, y_m: F64, min_range_m: float = 1.0
) -> F64: ...
def ap_importance_db(heard_rss_dbm: list[float], rp_count: int, missing_rss_dbm: float = -100.0) -> float: ...

# --- pdr (pedestrian dead reckoning, strategy dr) ---

class StepModel:
    law: str
    device: str
    params: dict[str, float]
    fit: Optional[dict[str, float]]
    @staticmethod
    def default(config: Optional[Config] = None) -> StepModel: ...
    @staticmethod
    def linear(
        a_m_per_hz: float, b_m_per_m2s4: float, c_m: float, device: str = "", d_m_per_rad: float = 0.0
    ) -> StepModel: ...
    @staticmethod
    def weinberg(k: float, device: str = "") -> StepModel: ...
    @staticmethod
    def from_toml(text: str) -> StepModel: ...
    def to_toml(self) -> str: ...
    def lengths_m(
        self,
        f_hz: Any,
        accel_var_m2s4: Any,
        swing_mps2: Any,
        config: Optional[Config] = None,
        dheading_rad: Any = None,
    ) -> F64: ...
    def segment_distances_m(self, segments: dict[str, Any]) -> F64: ...

def detect_steps(recording: Recording, config: Optional[Config] = None) -> dict[str, Any]: ...
def step_segments(recordings: list[Recording], config: Optional[Config] = None) -> dict[str, F64]: ...
def fit_step_model_segments(
    segments: dict[str, Any], law: str = "linear", device: str = "", config: Optional[Config] = None
) -> StepModel: ...
def plausible_segments(segments: dict[str, Any], config: Optional[Config] = None) -> npt.NDArray[np.bool_]: ...

class PositionFilter:
    t_s: float
    position_m: tuple[float, float]
    heading_rad: float
    step_scale: float
    cov_xy_m2: list[list[float]]
    covariance: list[list[float]]
    steps: int
    def __init__(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        heading_rad: float,
        floor: int = 0,
        config: Optional[Config] = None,
        position_sigma_m: Optional[float] = None,
        heading_sigma_rad: Optional[float] = None,
    ) -> None: ...
    def predict_step(self, t_s: float, length_m: float, dheading_rad: float) -> None: ...
    def update_position(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        sigma_m: Optional[float] = None,
        cov_m2: Optional[list[list[float]]] = None,
        source: str = "known",
        max_innovation_m: float = ...,
        max_nis: float = ...,
        adaptive: bool = False,
    ) -> dict[str, Any]: ...

# Site maps and the site survey (indoornav.survey).

class SiteMap:
    site: str
    frame: dict[str, Any]
    floors: list[int]
    floor_plan: Optional[dict[str, Any]]
    floor_transitions: list[dict[str, Any]]
    storey_height_m: Optional[float]
    walks: list[dict[str, Any]]
    mag: dict[str, npt.NDArray[Any]]
    wifi: dict[str, npt.NDArray[Any]]
    aps: dict[str, Any]
    config_toml: str
    software_version: str
    mag_rp_count: int
    wifi_rp_count: int
    ap_count: int
    def __eq__(self, other: object) -> bool: ...

def read_site_map(path: str) -> SiteMap: ...
def write_site_map(path: str, map: SiteMap, progress: Optional[Any] = None) -> None: ...
def site_map_schema_version() -> int: ...

class SurveyBuilder:
    walk_count: int
    def __init__(self, config: Optional[Config] = None) -> None: ...
    def add_recording(self, recording: Recording) -> dict[str, Any]: ...
    def add_walk_with_inputs(
        self,
        recording: Recording,
        step_t_s: F64,
        step_heading_rad: F64,
        step_length_m: Optional[F64] = None,
        mag_t_s: Optional[F64] = None,
        mag_feat_ut: Optional[F64] = None,
    ) -> dict[str, Any]: ...
    def finish(self, localize_aps: bool = True) -> SiteMap: ...
    def walk_reports(self) -> list[dict[str, Any]]: ...

def label_walk(
    recording: Recording,
    step_t_s: F64,
    step_heading_rad: F64,
    step_length_m: Optional[F64] = None,
    t_s: Optional[F64] = None,
    config: Optional[Config] = None,
) -> dict[str, Any]: ...
def survey_quality(map: SiteMap, config: Optional[Config] = None) -> dict[str, Any]: ...
def magnetic_windows(map: SiteMap, window_steps: int = 10) -> dict[str, npt.NDArray[Any]]: ...
def weighted_ap_counts(map: SiteMap) -> F64: ...

# --- fusion engine (indoornav.locate) ---

class PreparedMap:
    wifi_rp_count: int
    ap_count: int
    mag_point_count: int
    floors: list[int]
    site: str
    notes: list[str]
    config_toml: str
    def __init__(self, site_map: Optional[SiteMap] = None, config: Optional[Config] = None) -> None: ...
    def ap_index(self, bssid: str) -> Optional[int]: ...

class Engine:
    def __init__(
        self,
        prepared: PreparedMap,
        strategy: str,
        config: Optional[Config] = None,
        start_pose: Optional[dict[str, Any]] = None,
        step_model: Optional[StepModel] = None,
        gyro_os_calibrated: Optional[bool] = None,
    ) -> None: ...
    def push_accel(self, t_s: float, x: float, y: float, z: float) -> None: ...
    def push_gyro(self, t_s: float, x: float, y: float, z: float) -> None: ...
    def push_mag(self, t_s: float, x: float, y: float, z: float) -> None: ...
    def push_wifi(self, t_s: float, scan: list[tuple[Any, float]]) -> None: ...
    def push_pressure(self, t_s: float, pressure_hpa: float) -> None: ...
    def push_ble(self, t_s: float, beacon: int, rss_dbm: float) -> None: ...
    def flush(self) -> None: ...
    def estimate(self) -> Optional[dict[str, Any]]: ...
    def diagnostics(self) -> dict[str, Any]: ...
    def drain(self) -> dict[str, Any]: ...
    def finish(self) -> dict[str, Any]: ...

def locate(
    prepared: PreparedMap,
    recording: Recording,
    strategy: str,
    config: Optional[Config] = None,
    init: Any = None,
    step_model: Optional[StepModel] = None,
    smooth: bool = False,
) -> dict[str, Any]: ...
def truth_start_pose(
    recording: Recording, config: Optional[Config] = None, step_model: Optional[StepModel] = None
) -> dict[str, Any]: ...
def known_start_truth_points(recording: Recording, config: Optional[Config] = None) -> int: ...
def fusion_strategies() -> list[tuple[str, str, str]]: ...
def fusion_condition_names() -> list[str]: ...
