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

# --- pdr (pedestrian dead reckoning, strategy dr) ---

class StepModel:
    law: str
    device: str
    params: dict[str, float]
    fit: Optional[dict[str, float]]
    @staticmethod
    def default(config: Optional[Config] = None) -> StepModel: ...
    @staticmethod
    def linear(a_m_per_hz: float, b_m_per_m2s4: float, c_m: float, device: str = "") -> StepModel: ...
    @staticmethod
    def weinberg(k: float, device: str = "") -> StepModel: ...
    @staticmethod
    def from_toml(text: str) -> StepModel: ...
    def to_toml(self) -> str: ...
    def lengths_m(
        self, f_hz: Any, accel_var_m2s4: Any, swing_mps2: Any, config: Optional[Config] = None
    ) -> F64: ...
    def segment_distances_m(self, segments: dict[str, Any]) -> F64: ...

def detect_steps(recording: Recording, config: Optional[Config] = None) -> dict[str, Any]: ...
def step_segments(recordings: list[Recording], config: Optional[Config] = None) -> dict[str, F64]: ...
def fit_step_model_segments(
    segments: dict[str, Any], law: str = "linear", device: str = "", config: Optional[Config] = None
) -> StepModel: ...
def plausible_segments(segments: dict[str, Any], config: Optional[Config] = None) -> npt.NDArray[np.bool_]: ...
def run_dr(
    recording: Recording, config: Optional[Config] = None, step_model: Optional[StepModel] = None
) -> dict[str, Any]: ...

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
        gate: str = "config",
        adaptive: bool = False,
    ) -> dict[str, Any]: ...
