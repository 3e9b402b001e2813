"""`indoornav info`: the table, the JSON shape, strict and lenient modes, one-line errors."""

from __future__ import annotations

import json

from indoornav.cli import main

KEYS = {"path", "format", "device", "duration_s", "rates_hz", "wifi_scans", "aps", "scan_period_s", "truth_points",
        "out_of_order", "stale_wifi", "skipped", "unknown_types"}


def test_info_over_the_shipped_sample(sample_data, capsys):
    assert main(["info", str(sample_data)]) == 0
    out = capsys.readouterr().out
    assert "26 recording(s)" in out and "OPPO PBCM10" in out and "samsung SM-G930F" in out
    assert "rates    accel" in out and "median scan period" in out


def test_info_json_has_exactly_the_documented_keys(sample_data, capsys):
    assert main(["info", "--json", str(sample_data / "ipin2023-floor0")]) == 0
    recs = json.loads(capsys.readouterr().out)["recordings"]
    assert len(recs) == 4
    for r in recs:
        assert set(r) == KEYS
        assert r["format"] == "ipin" and r["truth_points"] == 14
        assert {"accel", "gyro", "mag", "pressure", "orientation"} <= set(r["rates_hz"])
        assert 1.9 < r["scan_period_s"] < 4.1
    # Repetitions 01-02 (SM-A520F) log the gyro at 100 Hz, 03-04 (SM-G930F) at 50 Hz.
    assert [round(r["rates_hz"]["gyro"] / 50) for r in recs] == [2, 2, 1, 1]


def _bad_log(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("% GetSensorData\nACCE;0.1;5.0;1;2;3;3\nGYRO;0.2;5.1;1;2;x;3\nPOSI;1;1;49.46;11.11;0;100\n")
    return p


def test_a_bad_file_is_one_line_and_exit_code_2(tmp_path, capsys, sample_data):
    p = _bad_log(tmp_path)
    assert main(["info", str(sample_data / "ipin2023-floor0"), str(p)]) == 2
    err = capsys.readouterr().err
    assert err == f"{p}:3: GYRO.z: `x` is not a number\n"


def test_lenient_mode_skips_and_counts(tmp_path, capsys):
    p = _bad_log(tmp_path)
    assert main(["info", "--json", "--lenient", str(p)]) == 0
    (r,) = json.loads(capsys.readouterr().out)["recordings"]
    assert r["skipped"] == {"not_a_number": 1} and r["truth_points"] == 1


def test_directory_without_logs_and_missing_paths_are_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello\n")
    assert main(["info", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"{tmp_path}: no log files found\n"
    assert main(["info", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_config_file_applies(sample_data, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[reader]\nwifi_stale_threshold_s = 600\n")
    walk = sample_data / "ilc2020-site2-F2/data/site2/F2/path_data_files/5dd60ec17da0810006e23f99.txt.gz"
    assert main(["info", "--json", "--config", str(cfg), str(walk)]) == 0
    (r,) = json.loads(capsys.readouterr().out)["recordings"]
    assert r["stale_wifi"] == 0


def test_a_canonical_directory_is_reported_as_such(sample_data, tmp_path, capsys):
    from indoornav import io as nio

    walk = sample_data / "ilc2020-site2-F2/data/site2/F2/path_data_files/5dd60ec17da0810006e23f99.txt.gz"
    nio.write_canonical(nio.read(walk), tmp_path / "walk")
    assert main(["info", "--json", str(tmp_path), str(walk)]) == 0
    canon, orig = json.loads(capsys.readouterr().out)["recordings"]
    assert canon["format"] == "canonical" and canon["path"] == str(tmp_path / "walk")
    assert {k: v for k, v in canon.items() if k not in ("path", "format")} == {
        k: v for k, v in orig.items() if k not in ("path", "format")
    }


def test_garbage_files_give_exit_code_2_and_one_line_never_a_traceback(tmp_path, capsys):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    heads = st.sampled_from([b"", b"% GetSensorData\n", b"#\tstartTime:1574135867970\n", b"\x1f\x8b"])

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(head=heads, body=st.binary(max_size=300))
    def run(head, body):
        p = tmp_path / "g.txt"
        p.write_bytes(head + body)
        code = main(["info", str(p)])
        out, err = capsys.readouterr()
        assert code in (0, 2)
        if code == 2:
            assert err.count("\n") == 1 and err.startswith(str(p)) and "Traceback" not in err

    run()
