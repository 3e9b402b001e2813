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
