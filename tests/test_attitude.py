"""The attitude filter from Python: the API on synthetic recordings (written in the canonical format), the
``indoornav calibrate`` command on the shipped sample, and regression figures on the shared real data."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import indoornav
from indoornav import io
from indoornav.attitude import FLAG_BITS, attitude, bias_at, convergence_time_s, flag_mask
from indoornav.cli import main

INJ_DPS = (3.0, -3.0, 3.0)
INJ_RPS = tuple(math.radians(v) for v in INJ_DPS)


def _quat_rotate_inv(q, v):
    """Rotates navigation-frame vectors ``v`` (n, 3) into the device frame of unit quaternions ``q`` (w first)."""
    w, x, y, z = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return v @ r  # (R^T v^T)^T


def write_still_phone(directory: Path, duration_s: float, bias_dps=(1.0, -2.0, 1.5), mag: bool = True, seed: int = 3):
    """A phone lying still (tilted, turned) for ``duration_s``: gyro 100 Hz with a constant bias, accelerometer
    and magnetometer 50 Hz, white noise; written as a canonical recording directory."""
    rng = np.random.default_rng(seed)
    directory.mkdir(parents=True, exist_ok=True)
    q = np.array([0.9, 0.2, -0.3, 0.25])
    q /= np.linalg.norm(q)
    tg = np.arange(0.0, duration_s, 0.01)
    gyro = np.radians(np.asarray(bias_dps)) + rng.normal(0, math.radians(0.1), (len(tg), 3))
    ta = np.arange(0.003, duration_s, 0.02)
    accel = _quat_rotate_inv(q, np.tile([0.0, 0.0, 9.81], (len(ta), 1))) + rng.normal(0, 0.03, (len(ta), 3))
    tm = np.arange(0.007, duration_s, 0.02)
    field = _quat_rotate_inv(q, np.tile([0.0, 21.0, -43.0], (len(tm), 1))) + rng.normal(0, 0.3, (len(tm), 3))

    def write(name, header, t, v):
        np.savetxt(directory / name, np.column_stack([t, v]), delimiter=",", header=header, comments="", fmt="%.9g")

    (directory / "meta.toml").write_text('format = "indoornav-canonical"\nversion = 1\ndevice = "synthetic"\n')
    write("gyro.csv", "t_s,x_rps,y_rps,z_rps", tg, gyro)
    write("accel.csv", "t_s,x_mps2,y_mps2,z_mps2", ta, accel)
    if mag:
        write("mag.csv", "t_s,x_ut,y_ut,z_ut", tm, field)
    return directory


def test_still_phone_bias_converges_and_arrays_are_consistent(tmp_path):
    rec = io.read(write_still_phone(tmp_path / "still", 40.0))
    res = indoornav.attitude(rec)
    n = len(res["t_s"])
    assert n > 300
    assert res["q_nav_device"].shape == (n, 4) and res["gyro_bias_rps"].shape == (n, 3)
    assert res["gyro_bias_std_rps"].shape == (n, 3) and res["heading_rad"].shape == (n,)
    assert res["flags"].dtype == np.uint32
    assert np.allclose(np.linalg.norm(res["q_nav_device"], axis=1), 1.0)
    assert np.all(np.diff(res["t_s"]) > 0)
    for key in ("q_nav_device", "heading_rad", "gyro_bias_rps", "gyro_bias_std_rps"):
        assert np.all(np.isfinite(res[key])), key
    err = np.degrees(res["gyro_bias_rps"][-1]) - np.array([1.0, -2.0, 1.5])
    assert np.abs(err).max() < 0.05, err
    # Uncertainty shrinks from the initial 5 deg/s.
    assert np.degrees(res["gyro_bias_std_rps"][-1]).max() < 0.2
    d = res["diagnostics"]
    assert d["magnetometer_used"] and d["alignment_used_mag"] and d["aligned_at_s"] == pytest.approx(1.0, abs=0.02)
    assert flag_mask(res, "accel")[5:].all() and flag_mask(res, "quasi_static").any()
    assert res["gyro_source"] == "calibrated" and res["notes"] == []
    # The gyro heading: one per epoch, starting at the attitude's heading; a still phone does not turn it.
    g = res["gyro_heading_rad"]
    assert g.shape == (n,) and np.all(np.isfinite(g))
    assert g[0] == pytest.approx(res["heading_rad"][0], abs=1e-9)
    assert np.degrees(np.ptp(g[n // 2 :])) < 1.0
    # The prior: raw here (no uncalibrated stream), either one on request, nothing else.
    assert res["gyro_bias_prior"] == "raw" and d["gyro_bias_prior"] == "raw"
    tight = attitude(rec, bias_prior="os_calibrated")
    assert tight["gyro_bias_prior"] == "os_calibrated"
    assert np.degrees(tight["gyro_bias_std_rps"][0]).max() < 0.31
    assert any("calibrated by the OS" in n for n in tight["notes"])
    with pytest.raises(ValueError, match="os_calibrated"):
        attitude(rec, bias_prior="tight")
    ends = d["qsmf_ends"]
    assert set(ends) == {"drift", "direction", "persistent", "gated"}
    assert 0.0 < d["qsmf_still_s"] <= d["qsmf_s"]


def test_bad_input_is_reported(tmp_path):
    short = io.read(write_still_phone(tmp_path / "short", 0.5))
    with pytest.raises(indoornav.InsufficientDataError, match="alignment_window_s"):
        attitude(short)
    no_mag = attitude(io.read(write_still_phone(tmp_path / "nomag", 12.0, mag=False)))
    assert not no_mag["diagnostics"]["magnetometer_present"] and not no_mag["diagnostics"]["magnetometer_used"]
    assert any("no magnetometer" in n for n in no_mag["notes"])
    assert not flag_mask(no_mag, "mag").any()
    rec = io.read(write_still_phone(tmp_path / "ok", 3.0))
    with pytest.raises(ValueError, match="gyro source"):
        attitude(rec, gyro="raw")
    with pytest.raises(indoornav.ConfigError, match="attitude.update_interval_s"):
        attitude(rec, indoornav.Config.from_toml("[attitude]\nupdate_interval_s = -1\n"))
    # The recording has no uncalibrated gyro stream.
    with pytest.raises(indoornav.InsufficientDataError, match="uncalibrated"):
        attitude(rec, gyro="uncalibrated")


def test_convergence_time_and_bias_at():
    t = np.arange(0.0, 30.0, 0.1)
    b = np.zeros((len(t), 3))
    b[t < 10.0, 2] = 1.0  # settles at t = 10 s
    res = {"t_s": t, "gyro_bias_rps": b}
    assert convergence_time_s(res, 0.1) == pytest.approx(10.0)
    assert np.array_equal(bias_at(res, 5.0), [0.0, 0.0, 1.0])
    assert bias_at(res, 31.0) is None
    # Settled only in the last 2 s: not shown to be converged.
    b2 = b.copy()
    b2[t < 28.0, 0] = 1.0
    assert convergence_time_s({"t_s": t, "gyro_bias_rps": b2}, 0.1) is None
    assert set(FLAG_BITS) >= {"accel", "mag", "quasi_static", "pseudo_velocity", "qsmf", "gap"}


def _ipin_sample(sample_data: Path) -> list[str]:
    logs = io.list_logs(sample_data / "ipin2023-floor0")
    assert len(logs) == 4
    return logs


def test_calibrate_command_json_and_plot(sample_data, tmp_path, capsys):
    logs = _ipin_sample(sample_data)
    out_json = tmp_path / "cal.json"
    out_png = tmp_path / "cal.png"
    code = main(["calibrate", logs[0], "--inject-gyro-bias-dps", "3,-3,3", "--json", str(out_json), "--plot", str(out_png)])
    assert code == 0
    doc = json.loads(out_json.read_text())
    assert list(doc) == ["walks"] and len(doc["walks"]) == 1
    w = doc["walks"][0]
    assert list(w) == [
        "walk",
        "device",
        "injected_dps",
        "gyro_bias_dps",
        "gyro_bias_std_dps",
        "gyro_bias_at_60s_dps",
        "converged_after_s",
    ]
    assert w["injected_dps"] == [3.0, -3.0, 3.0] and w["device"] == "samsung SM-A520F"
    assert all(math.isfinite(v) for v in w["gyro_bias_dps"] + w["gyro_bias_std_dps"] + w["gyro_bias_at_60s_dps"])
    # The estimate carries the injection (the phone's own residual bias is a fraction of a deg/s).
    assert np.allclose(w["gyro_bias_dps"], INJ_DPS, atol=0.8)
    assert out_png.stat().st_size > 10_000
    assert "converged" in capsys.readouterr().out
    # Bad flag value and an unreadable path.
    with pytest.raises(SystemExit):
        main(["calibrate", logs[0], "--inject-gyro-bias-dps", "3,3"])
    assert main(["calibrate", str(tmp_path / "missing.txt")]) == 2


def _recovered_injection_dps(rec, t_s: float = 60.0, gyro: str = "calibrated") -> np.ndarray:
    """Estimate with the injection minus estimate without, minus the injection, at ``t_s`` (or at the end of a
    shorter walk). Both runs take the raw gyro prior: a stream with an injected bias is a raw gyro."""
    a = attitude(rec, gyro=gyro, bias_prior="raw")
    b = attitude(rec.with_gyro_bias(INJ_RPS), gyro=gyro, bias_prior="raw")
    tq = min(t_s, float(a["t_s"][-1]))
    return np.degrees(bias_at(b, tq) - bias_at(a, tq)) - np.array(INJ_DPS)


def test_injected_bias_is_recovered_on_the_shipped_sample(sample_data):
    errs = np.array([_recovered_injection_dps(io.read(log)) for log in _ipin_sample(sample_data)])
    rms = np.sqrt((errs**2).mean(axis=0))
    # Goal of the issue: 0.05 deg/s (the thesis reached 0.10-0.13).
    assert rms.max() < 0.05, rms


@pytest.mark.shared_data
def test_injected_bias_recovery_on_the_shared_data(shared_data):
    """Regression figures of docs/algorithms/attitude.md: RMS per axis per phone of the recovered injection
    after 60 s (at the end of walks shorter than that)."""
    per_phone: dict[str, list[np.ndarray]] = {}
    for ds in ("ipin2023-floor0", "ilc2020-site2-F2"):
        for log in io.list_logs(shared_data / ds):
            rec = io.read(log)
            per_phone.setdefault(rec.device, []).append(_recovered_injection_dps(rec))
    rms = {dev: np.sqrt((np.array(v) ** 2).mean(axis=0)) for dev, v in per_phone.items()}
    assert set(rms) == {"samsung SM-A520F", "samsung SM-G930F", "OPPO PBCM10"}
    assert len(per_phone["OPPO PBCM10"]) == 43
    # IPIN: 60 s of each log, with the 20-40 s calibration dance and the static period in it.
    assert rms["samsung SM-A520F"].max() < 0.05, rms
    assert rms["samsung SM-G930F"].max() < 0.05, rms
    # Microsoft: walks of 10-100 s (median 26 s), phone flat, no static period: the vertical axis is
    # observed only by the magnetometer in quasi-static field periods.
    assert rms["OPPO PBCM10"][:2].max() < 0.15 and rms["OPPO PBCM10"][2] < 0.35, rms


@pytest.mark.shared_data
def test_android_and_static_references_on_the_shared_data(shared_data):
    """Against Android's own bias (Microsoft logs, uncalibrated gyro) and the mean gyro over each IPIN log's
    static period; bounds are regression figures (both references carry errors of their own)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    from attitude_eval import static_period

    d_android = []
    for log in io.list_logs(shared_data / "ilc2020-site2-F2"):
        rec = io.read(log)
        res = attitude(rec, gyro="uncalibrated")
        d_android.append(np.degrees(res["gyro_bias_rps"][-1] - rec.gyro_uncal_bias_rps[-1]))
    d_static = []
    for log in io.list_logs(shared_data / "ipin2023-floor0"):
        rec = io.read(log)
        res = attitude(rec)
        s0, s1 = static_period(rec)
        assert 25.0 <= s0 < s1 < rec.truth_t_s[0]
        m = (rec.gyro_t_s >= s0) & (rec.gyro_t_s < s1)
        d_static.append(np.degrees(bias_at(res, s1) - rec.gyro_rps[m].mean(axis=0)))
    rms_a = np.sqrt((np.array(d_android) ** 2).mean(axis=0))
    rms_s = np.sqrt((np.array(d_static) ** 2).mean(axis=0))
    assert rms_s.max() < 0.4, rms_s
    assert rms_a[:2].max() < 0.6 and rms_a[2] < 1.5, rms_a
