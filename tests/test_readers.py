"""The readers on the real sample shipped in data/: golden figures, canonical round trip, errors, landmarks."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import indoornav
from indoornav import ReadError
from indoornav import io as nio

ILC_WALK = "ilc2020-site2-F2/data/site2/F2/path_data_files/5dd60ec17da0810006e23f99.txt.gz"
IPIN_DIR = "ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"
IPIN_LOG = f"{IPIN_DIR}/IPIN2023_T3_TrainingTrial01_repetition03.txt.gz"


def test_golden_ilc_walk(sample_data):
    r = nio.read(sample_data / ILC_WALK)
    assert r.format == "ilc2020" and r.device == "OPPO PBCM10" and r.floor == "F2"
    assert r.start_unix_ns == 1574309161573 * 1_000_000
    # Counted by hand from the file (grep -c of each type).
    for attr in ("accel_t_s", "gyro_t_s", "mag_t_s", "orientation_t_s", "gyro_uncal_t_s", "mag_uncal_t_s"):
        assert len(getattr(r, attr)) == 718, attr
    assert r.stats["records"]["TYPE_WIFI"] == 2692
    assert r.accel_t_s[0] == pytest.approx(0.156) and r.accel_t_s[-1] == pytest.approx(14.393)
    assert len(r.wifi["scan_t_s"]) == 6
    assert len(r.truth_t_s) == 4
    assert r.truth_t_s[0] == pytest.approx(0.013)
    assert r.truth_xy_m[0].tolist() == [138.33128, 146.61128]
    assert set(r.truth_floor.tolist()) == {1}
    plan = r.floor_plan
    assert plan is not None and plan["width_m"] == pytest.approx(236.71181213998395)
    assert plan["image_path"].endswith("floor_image.png")
    assert r.stats["ignored_types"]["TYPE_BLU4"] == 370
    # Android's gyro bias estimate is kept with the uncalibrated gyro: raw - bias is the calibrated value.
    assert r.gyro_uncal_bias_rps.shape == (718, 3)
    q = r.orientation_q_nav_device
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_golden_ipin_log(sample_data):
    r = nio.read(sample_data / IPIN_LOG)
    assert r.format == "ipin" and r.device == "samsung SM-G930F"
    for attr, n in (("accel_t_s", 10052), ("gyro_t_s", 10052), ("mag_t_s", 10052), ("orientation_t_s", 10052),
                    ("pressure_t_s", 2010)):
        assert len(getattr(r, attr)) == n, attr
    # Sensor-timed, shifted by the 1% quantile (lower rank) of AppTimestamp - SensorTimestamp, computed here
    # from the file's text.
    acce = [line.split(";") for line in _lines(sample_data, IPIN_LOG, None) if line.startswith("ACCE;")]
    app = np.array([float(a[1]) for a in acce])
    sensor = np.array([float(a[2]) for a in acce])
    offset = np.quantile(app - sensor, 0.01, method="lower")
    t = r.accel_t_s
    assert np.allclose(t, sensor + offset, rtol=0, atol=1e-9)
    # The app stamps a sample after it was captured: only the 1% below the quantile come out later.
    assert np.mean(t > app + 1e-9) <= 0.011
    assert t[-1] - t[0] == pytest.approx(5252.0854 - 5050.9480, abs=1e-9)
    assert len(r.wifi["scan_t_s"]) == 101
    assert len(r.truth_t_s) == 14 and r.truth_t_s[0] == pytest.approx(61.3811)
    assert r.frame["origin_lat_deg"] == 49.46115181 and "calib_mapa_Nuremberg.cal" in r.frame["description"]
    assert r.stats["ignored_types"] == {"GNSS": 392, "LIGH": 1117, "PROX": 2, "SOUN": 402}


def _enu_by_hand(lat, lon, lat0, lon0):
    """East/north metres from the WGS84 meridian and prime-vertical radii of curvature at the mid latitude
    (an independent formula; second-order terms are below a millimetre at 100 m)."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    phi = math.radians((lat + lat0) / 2)
    w = math.sqrt(1 - e2 * math.sin(phi) ** 2)
    m = a * (1 - e2) / w**3
    n = a / w
    return n * math.cos(phi) * math.radians(lon - lon0), m * math.radians(lat - lat0)


def test_two_ipin_landmarks_match_a_hand_computation(sample_data):
    r = nio.read(sample_data / IPIN_LOG)
    lat0, lon0 = 49.46115181, 11.11114911  # image centre in calib_mapa_Nuremberg.cal
    for k, (lat, lon) in ((0, (49.461316433032, 11.110964442580)), (3, (49.461189617035, 11.110861103429))):
        e, n = _enu_by_hand(lat, lon, lat0, lon0)
        assert r.truth_xy_m[k][0] == pytest.approx(e, abs=0.02)
        assert r.truth_xy_m[k][1] == pytest.approx(n, abs=0.02)
    # Landmark 1 is about 13.4 m west and 18.3 m north of the map centre.
    assert r.truth_xy_m[0] == pytest.approx([-13.39, 18.31], abs=0.01)


def test_gzip_and_plain_read_the_same(sample_data, tmp_path):
    raw = tmp_path / "walk.txt"
    raw.write_bytes(gzip.decompress((sample_data / IPIN_LOG).read_bytes()))
    a, b = nio.read(raw), nio.read(sample_data / IPIN_LOG)
    assert np.array_equal(a.accel_mps2, b.accel_mps2) and np.array_equal(a.truth_t_s, b.truth_t_s)
    assert a.wifi["row_rss_dbm"].tobytes() == b.wifi["row_rss_dbm"].tobytes()
    # Away from the dataset there is no .cal: the origin is the first landmark.
    assert "first POSI landmark" in a.frame["description"] and a.truth_xy_m[0].tolist() == [0.0, 0.0]


ARRAYS = [
    "accel_t_s", "accel_mps2", "gyro_t_s", "gyro_rps", "mag_t_s", "mag_ut", "pressure_t_s", "pressure_hpa",
    "orientation_t_s", "orientation_q_nav_device", "gyro_uncal_t_s", "gyro_uncal_rps", "gyro_uncal_bias_rps",
    "mag_uncal_t_s", "mag_uncal_ut", "mag_uncal_bias_ut", "truth_t_s", "truth_xy_m", "truth_floor",
]


@pytest.mark.parametrize("rel", [ILC_WALK, IPIN_LOG])
def test_canonical_round_trip_is_bit_exact(sample_data, tmp_path, rel):
    r = nio.read(sample_data / rel)
    nio.write_canonical(r, tmp_path / "rec")
    back = nio.read(tmp_path / "rec")
    for a in ARRAYS:
        x, y = getattr(r, a), getattr(back, a)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), a
    for k in r.wifi:
        assert r.wifi[k].tobytes() == back.wifi[k].tobytes(), k
    for k in r.ble:
        assert r.ble[k].tobytes() == back.ble[k].tobytes(), k
    for a in ("format", "path", "device", "site", "floor", "start_unix_ns", "bssids", "ssids", "ble_ids", "frame",
              "floor_plan", "stats"):
        assert getattr(r, a) == getattr(back, a), a
    # The files are plain CSV with units in the column names.
    assert (tmp_path / "rec" / "accel.csv").read_text().splitlines()[0] == "t_s,x_mps2,y_mps2,z_mps2"


def test_read_many_and_list_logs(sample_data):
    logs = nio.list_logs(sample_data)
    assert len(logs) == 26 and logs == sorted(logs)
    recs = nio.read_many(sample_data / IPIN_DIR)
    assert [r.device for r in recs] == ["samsung SM-A520F"] * 2 + ["samsung SM-G930F"] * 2


def test_read_errors_carry_path_line_field_and_reason(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text("% GetSensorData\nACCE;0.1;5.0;1;2;3;3\nACCE;0.2;5.1;1;NaN;3;3\nACCE;0.3;5.2;1;2;3;3\n")
    with pytest.raises(ReadError) as e:
        nio.read(p)
    assert (e.value.path, e.value.line, e.value.field) == (str(p), 3, "ACCE.y")
    assert e.value.reason == "`NaN` is not finite"
    r = nio.read(p, strict=False)
    assert len(r.accel_t_s) == 2 and r.stats["skipped"] == {"not_finite": 1}
    assert issubclass(ReadError, indoornav.IndoornavError)
    with pytest.raises(ReadError, match="empty"):
        (tmp_path / "e.txt").write_text("")
        nio.read(tmp_path / "e.txt")
    with pytest.raises(ReadError, match="no log files"):
        (tmp_path / "d").mkdir()
        nio.list_logs(tmp_path / "d")
    with pytest.raises(ValueError):
        nio.read(p, format="csv")


def test_config_reaches_the_reader(sample_data, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[reader]\nwifi_stale_threshold_s = 600\n")
    r = nio.read(sample_data / ILC_WALK, config=cfg)
    assert r.stats["stale_wifi"] == 0 and len(r.wifi["row_ap"]) == 2692 - r.stats["duplicate_wifi"]


_SAMPLE_LINES: dict[str, list[str]] = {}


def _lines(sample_data, rel, limit=400):
    if rel not in _SAMPLE_LINES:
        _SAMPLE_LINES[rel] = gzip.decompress((sample_data / rel).read_bytes()).decode().splitlines()
    return _SAMPLE_LINES[rel][:limit]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    which=st.sampled_from([ILC_WALK, IPIN_LOG]),
    k=st.integers(min_value=0, max_value=390),
    pos=st.integers(min_value=0, max_value=200),
    text=st.text(alphabet=st.characters(blacklist_characters="\r\n", blacklist_categories=("Cs",)), max_size=6),
    cut=st.booleans(),
)
def test_mutated_real_lines_raise_read_error_on_that_line(sample_data, tmp_path, which, k, pos, text, cut):
    lines = list(_lines(sample_data, which))
    if which == ILC_WALK:
        lines.append("#\tendTime:1574309175600")
    k = min(k, len(lines) - 2)
    line = lines[k]
    pos = min(pos, len(line))
    lines[k] = line[:pos] + text + ("" if cut else line[pos + 1:])
    p = tmp_path / "m.txt"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        nio.read(p)
    except ReadError as e:
        assert e.line == k + 1, (e, lines[k])
    # Lenient mode never raises on a line.
    nio.read(p, strict=False)
