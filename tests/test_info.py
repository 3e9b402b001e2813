"""`indoornav info`: the table, the JSON shape, strict and lenient modes, one-line errors."""

from __future__ import annotations

import json
import re

from indoornav.cli import main

KEYS = {"path", "format", "device", "duration_s", "rates_hz", "wifi_scans", "aps", "scan_period_s", "truth_points",
        "out_of_order", "stale_wifi", "skipped", "unknown_types", "plausibility", "warnings"}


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
    assert err == f"indoornav info: error: {p}:3: GYRO.z: `x` is not a number\n"


def test_lenient_mode_skips_and_counts(tmp_path, capsys):
    p = _bad_log(tmp_path)
    assert main(["info", "--json", "--lenient", str(p)]) == 0
    (r,) = json.loads(capsys.readouterr().out)["recordings"]
    assert r["skipped"] == {"not_a_number": 1} and r["truth_points"] == 1


def test_directory_without_logs_and_missing_paths_are_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello\n")
    assert main(["info", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"indoornav info: error: {tmp_path}: no log files found\n"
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
            assert err.count("\n") == 1 and err.startswith(f"indoornav info: error: {p}") and "Traceback" not in err

    run()


def _walk_text(sample_data):
    """The held-out Microsoft walk of the demo (25.6 s), as text."""
    import gzip

    logs = sorted((sample_data / "ilc2020-site2-F2").rglob("*.txt.gz"))
    return gzip.decompress(logs[-1].read_bytes()).decode("utf-8")


def _info_json(path, capsys, *extra):
    assert main(["info", "--json", *extra, str(path)]) == 0
    (r,) = json.loads(capsys.readouterr().out)["recordings"]
    return r


def test_a_byte_order_mark_and_crlf_read_identically_and_a_cut_file_stays_cut(sample_data, tmp_path, capsys):
    # Issue 18, defect 6: a byte-order mark hid the header (startTime counted as an unknown type, a cut file not
    # recognised as cut).
    text = _walk_text(sample_data)
    clean = tmp_path / "clean.txt"
    clean.write_text(text, encoding="utf-8")
    ref = _info_json(clean, capsys)
    for name, variant in [("bom", "\ufeff" + text), ("crlf", text.replace("\n", "\r\n")),
                          ("both", "\ufeff" + text.replace("\n", "\r\n"))]:  # fmt: skip
        p = tmp_path / f"{name}.txt"
        p.write_bytes(variant.encode("utf-8"))
        got = _info_json(p, capsys)
        assert {**got, "path": ""} == {**ref, "path": ""}, name
    cut = tmp_path / "cut.txt"
    cut.write_bytes(("\ufeff" + text[: len(text) // 2]).encode("utf-8"))
    assert main(["info", str(cut)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"indoornav info: error: {cut}:") and "truncated" in err and err.count("\n") == 1


def test_a_concatenated_walk_and_a_negative_timestamp_are_errors_or_warnings(sample_data, tmp_path, capsys):
    # Issue 18, defect 7: a walk concatenated with itself read as one walk at many times the sample rate, a
    # negative timestamp gave a duration of 3.1e9 s; both without a warning.
    text = _walk_text(sample_data)
    clean = tmp_path / "clean.txt"
    clean.write_text(text, encoding="utf-8")
    ref = _info_json(clean, capsys)
    lines = text.split("\n")
    n_header = sum(1 for ln in lines if ln.startswith("#") and "endTime" not in ln)
    twice = tmp_path / "twice.txt"
    twice.write_text(text + text, encoding="utf-8")
    assert main(["info", str(twice)]) == 2
    err = capsys.readouterr().err
    # One line naming file, line and field: a record at the start of the second copy, whose stream goes back
    # by about the walk's length.
    m = re.match(rf"indoornav info: error: {re.escape(str(twice))}:(\d+): (TYPE_\w+)\.time_ms: time goes back (\d+\.\d+) s", err)
    assert m and err.count("\n") == 1, err
    copy2 = len(lines) + n_header
    line, ty, back = int(m[1]), m[2], float(m[3])
    assert copy2 <= line < copy2 + 10 and (text + text).split("\n")[line - 1].split("\t")[1] == ty
    assert 20.0 < back < 26.0
    got = _info_json(twice, capsys, "--lenient")
    assert got["duration_s"] == ref["duration_s"] and got["rates_hz"] == ref["rates_hz"]
    assert got["plausibility"]["accel"]["time_backwards"] == ref_count(text, "TYPE_ACCELEROMETER")
    assert any("time goes back" in w for w in got["warnings"])
    assert main(["info", "--lenient", str(twice)]) == 0
    assert "WARNING  accel:" in capsys.readouterr().out

    k = next(i for i, ln in enumerate(lines) if "\tTYPE_GYROSCOPE\t" in ln)
    neg = list(lines)
    neg[k] = "-1" + neg[k][neg[k].index("\t"):]
    p = tmp_path / "negative.txt"
    p.write_text("\n".join(neg), encoding="utf-8")
    assert main(["info", str(p)]) == 2
    assert capsys.readouterr().err.startswith(f"indoornav info: error: {p}:{k + 1}: TYPE_GYROSCOPE.time_ms: time is ")
    got = _info_json(p, capsys, "--lenient")
    assert got["duration_s"] == ref["duration_s"] and got["plausibility"] == {"gyro": {"time_backwards": 1}}


def ref_count(text, ty):
    return sum(1 for ln in text.split("\n") if f"\t{ty}\t" in ln)
