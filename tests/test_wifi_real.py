"""WiFi positioning on the real IPIN walks, cross-device (issue 7): maps from one phone's walks only, test on
the other phone's, scored per scan against the truth (scripts/wifi_eval.py). Regression figures of
docs/algorithms/wifi-fingerprinting.md with some margin."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from indoornav._core import Config

REPO = Path(__file__).resolve().parent.parent


def _wifi_eval():
    spec = importlib.util.spec_from_file_location("wifi_eval", REPO / "scripts" / "wifi_eval.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules["wifi_eval"] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def cross_device(shared_data):
    root = shared_data / "ipin2023-floor0"
    if not root.is_dir():
        pytest.skip(f"{root} not found")
    we = _wifi_eval()
    cfg = Config.default()
    return we, cfg, we.prepare(root, "cross-device", cfg)


@pytest.mark.parametrize("method", ["wifi", "wifi-profile"])
def test_cross_device_p75_under_5_m_both_ways(cross_device, method):
    we, cfg, folds = cross_device
    assert len(folds) == 2
    for fold in folds:
        rows = we.run_fold(fold, method, cfg)
        s = we.summary(rows)
        # Measured: wifi 4.55 / 4.37 m, wifi-profile 4.26 / 3.79 m; accepted 99.5 % and more.
        assert s["accepted_share"] > 0.95, (fold.name, s)
        assert s["p75_m"] < 5.0, (fold.name, s)
        assert s["over_10m_share"] < 0.08, (fold.name, s)


def test_the_low_reading_phone_gets_a_negative_offset(cross_device):
    we, cfg, folds = cross_device
    by_device = {}
    for fold in folds:
        for r in we.run_fold(fold, "wifi", cfg):
            by_device.setdefault(r["device"], []).append(r["device_offset_db"])
    med = {d: float(np.median(v)) for d, v in by_device.items()}
    # wifi.max_device_offset_db is 20 dB. The SM-G930F reads several dB below the SM-A520F at the same place: opposite signs, a few dB each.
    g930 = next(v for d, v in med.items() if "G930F" in d)
    a520 = next(v for d, v in med.items() if "A520F" in d)
    assert g930 < -2.0 and a520 > 2.0, med
    assert all(np.isfinite(v).all() and np.max(np.abs(v)) <= 20.0 for v in by_device.values())
