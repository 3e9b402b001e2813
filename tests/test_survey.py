"""Walk-survey labelling and site-map building from Python, on synthetic walks with known truth."""

from __future__ import annotations

import numpy as np
import pytest

import indoornav
from indoornav.survey import SurveyBuilder, label_walk, survey_quality, weighted_ap_counts
from indoornav.mapplots import wap_band_weights

from test_survey_synth import APS, Walk, field_ut, read

L_PATH = [(0.0, 0.0), (0.0, 12.0), (9.0, 12.0), (9.0, 30.0)]


def test_labelling_reproduces_a_known_path(tmp_path):
    w = Walk(L_PATH)
    rec = read(w.write_canonical(tmp_path / "w"))
    # The phone's heading is off by 1 rad and its PDR steps are 25 % long: the labelling removes both.
    t = np.linspace(w.truth_t[0], w.truth_t[-1], 777)
    lab = label_walk(rec, w.step_t, w.step_heading + 1.0, np.full(len(w.step_t), 0.75), t_s=t)
    truth = w.position(t)
    err = np.hypot(lab["x_m"] - truth[:, 0], lab["y_m"] - truth[:, 1])
    assert err.max() < 1e-6
    assert np.all(lab["floor"] == 0)
    links = lab["links"]
    assert list(links["mode"]) == ["similarity"] * 3
    # The residual before correction is the 25 % overshoot of each leg.
    np.testing.assert_allclose(links["residual_m"], 0.25 * links["truth_distance_m"], rtol=1e-6)
    assert abs(lab["heading_offset_rad"] + 1.0) < 1e-9
    # Outside the truth span there is no label.
    out = label_walk(rec, w.step_t, w.step_heading, t_s=np.array([0.0, w.truth_t[-1] + 1.0]))
    assert np.all(np.isnan(out["x_m"]))


def test_a_walk_with_one_truth_point_is_a_clear_error(tmp_path):
    w = Walk([(0.0, 0.0), (5.0, 0.0)])
    d = w.write_canonical(tmp_path / "short")
    lines = (d / "truth.csv").read_text().splitlines()
    (d / "truth.csv").write_text("\n".join(lines[:2]) + "\n")
    rec = read(d)
    with pytest.raises(indoornav.InsufficientDataError, match="short.*at least two"):
        label_walk(rec, w.step_t, w.step_heading)
    b = SurveyBuilder()
    with pytest.raises(indoornav.InsufficientDataError):
        b.add_walk_with_inputs(rec, w.step_t, w.step_heading)


def test_truth_on_two_floors_splits_the_walk(tmp_path):
    w = Walk([(0.0, 0.0), (0.0, 10.0), (0.0, 20.0), (10.0, 20.0)])
    rec = read(w.write_canonical(tmp_path / "stairs", floors=lambda i: 0 if i < 2 else 1))
    t = np.linspace(w.truth_t[0], w.truth_t[-1], 301)
    lab = label_walk(rec, w.step_t, w.step_heading, t_s=t)
    assert len(lab["segments"]) == 2 and len(lab["floor_changes"]) == 1
    between = (t > w.truth_t[1]) & (t < w.truth_t[2])
    assert np.all(np.isnan(lab["x_m"][between]))
    assert set(lab["floor"][t <= w.truth_t[1]]) == {0} and set(lab["floor"][t >= w.truth_t[2]]) == {1}


def test_a_synthetic_site_gives_the_field_back_at_every_rp(tmp_path):
    b = SurveyBuilder()
    for i, corners in enumerate([L_PATH, [(9.0, 30.0), (20.0, 30.0), (20.0, 10.0)]]):
        w = Walk(corners)
        rec = read(w.write_canonical(tmp_path / f"w{i}"))
        mt, mf = w.mag_features()
        report = b.add_walk_with_inputs(rec, w.step_t, w.step_heading - 0.3, None, mt, mf)
        assert report["mag_paths"] == 1 and report["wifi_rps"] > 5
    site = b.finish(localize_aps=False)
    mag = site.mag
    expect = field_ut(mag["x_m"], mag["y_m"])
    got = np.stack([mag["b_ut"], mag["b_d_ut"], mag["b_h_ut"]], 1)
    assert np.abs(got - expect).max() < 0.02
    # RPs at most 0.1 m apart along each path, in walking order.
    for p in range(len(mag["path_start"])):
        s = mag["s_m"][mag["path"] == p]
        assert np.all(np.diff(s) > 0) and np.diff(s).max() <= 0.1 + 1e-9
    assert site.floors == [0] and len(site.walks) == 2


def test_the_full_pipeline_gives_the_field_back_from_raw_sensors(tmp_path):
    """Raw accelerometer, gyroscope and magnetometer of a synthetic walker through attitude, PDR, magnetic
    features and labelling: the RPs carry the known field at their labelled positions."""
    w = Walk([(0.0, 0.0), (0.0, 12.0), (9.0, 12.0), (9.0, 30.0), (20.0, 30.0)])
    rec = read(w.write_canonical(tmp_path / "raw"))
    b = SurveyBuilder()
    report = b.add_recording(rec)
    links = report["labelling"]["links"]
    assert list(links["mode"]) == ["similarity"] * 4
    # The step detector finds the 83 steps within one or two; the labelled step length is the true 0.6 m.
    assert abs(int(links["steps"].sum()) - len(w.step_t)) <= 2
    np.testing.assert_allclose(links["labelled_step_length_m"], 0.6, atol=0.03)
    assert np.all(links["residual_m"] < 1.5)
    site = b.finish()
    mag = site.mag
    err = np.abs(np.stack([mag["b_ut"], mag["b_d_ut"], mag["b_h_ut"]], 1) - field_ut(mag["x_m"], mag["y_m"]))
    assert np.median(err) < 0.2 and err.max() < 1.0, (np.median(err), err.max())
    assert site.mag_rp_count > 0.95 * 10 * (12 + 9 + 18 + 11)


def test_the_survey_localises_known_aps_within_their_ellipses(tmp_path):
    """Three survey walks with seeded 3 dB shadowing on the RSS of three APs at known positions, through the
    survey builder to the site map: each AP is estimated and flagged ok, its true position lies inside its
    99 % ellipse (squared Mahalanobis distance under 9.21, chi-square with 2 dof), its path-loss exponent is
    near the true 2.5, and its covariance is symmetric and positive definite."""
    paths = [L_PATH, [(9.0, 30.0), (20.0, 30.0), (20.0, 10.0)], [(20.0, 10.0), (30.0, 10.0), (30.0, 0.0), (5.0, 0.0)]]
    b = SurveyBuilder()
    for i, corners in enumerate(paths):
        w = Walk(corners)
        rec = read(w.write_canonical(tmp_path / f"w{i}", rss_noise_db=3.0, seed=11 + i))
        b.add_walk_with_inputs(rec, w.step_t, w.step_heading)
    aps = b.finish().aps
    assert sorted(aps["bssid"]) == sorted(APS)
    for i, bssid in enumerate(aps["bssid"]):
        assert aps["flag"][i] == "ok", (bssid, aps["flag"][i])
        cov = np.asarray(aps["cov"][i])[:2, :2]
        np.testing.assert_allclose(cov, cov.T, rtol=1e-9, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(cov) > 0), cov
        d = np.array([aps["x_m"][i], aps["y_m"][i]]) - np.array(APS[bssid])
        m2 = float(d @ np.linalg.solve(cov, d))  # squared Mahalanobis distance of the truth
        assert m2 < 9.21, (bssid, d, cov, m2)
        assert np.hypot(*d) < 3.0, (bssid, d)
        assert abs(aps["path_loss_exponent"][i] - 2.5) < 0.5, (bssid, aps["path_loss_exponent"][i])


def test_weighted_ap_count_uses_the_thesis_bands(tmp_path):
    np.testing.assert_array_equal(
        wap_band_weights(np.array([-40.0, -60.0, -60.5, -70.0, -84.0, -85.0, -85.5, -99.0])),
        [1.0, 0.75, 0.75, 0.5, 0.5, 0.5, 0.0, 0.0],
    )
    w = Walk(L_PATH)
    rec = read(w.write_canonical(tmp_path / "w"))
    b = SurveyBuilder()
    b.add_walk_with_inputs(rec, w.step_t, w.step_heading)
    site = b.finish(localize_aps=False)
    wap = weighted_ap_counts(site)
    wifi = site.wifi
    expect = np.bincount(wifi["row_rp"], weights=wap_band_weights(wifi["row_rss_dbm"]), minlength=site.wifi_rp_count)
    np.testing.assert_allclose(wap, expect)
    q = survey_quality(site)
    assert q["weighted_aps_per_scan"]["count"] == site.wifi_rp_count


def test_survey_command_builds_a_map_and_names_a_bad_walk(tmp_path, capsys):
    from indoornav import cli
    from indoornav.survey import load_site_map

    good = Walk(L_PATH).write_canonical(tmp_path / "good")
    bad = Walk([(0.0, 0.0), (5.0, 0.0)]).write_canonical(tmp_path / "bad")
    lines = (bad / "truth.csv").read_text().splitlines()
    (bad / "truth.csv").write_text("\n".join(lines[:2]) + "\n")
    out = tmp_path / "site.db"
    # Strict: the bad walk stops the run with its name, and nothing is written.
    assert cli.main(["survey", str(good), str(bad), "--out", str(out), "--quiet"]) == 2
    assert "bad" in capsys.readouterr().err and not out.exists()
    # Lenient: the bad walk is left out and named; exit code 1 (partial).
    report = tmp_path / "report.json"
    code = cli.main(["survey", str(good), str(bad), "--out", str(out), "--skip-bad-walks", "--report", str(report)])
    captured = capsys.readouterr()
    assert code == 1 and "skipped" in captured.err and "at least two" in captured.err
    assert "[" in captured.err  # the progress bar
    site = load_site_map(out)
    assert [w["name"] for w in site.walks] == ["good"]
    import json

    rep = json.loads(report.read_text())
    assert rep[0]["name"] == "good" and len(rep[0]["labelling"]["links"]["residual_m"]) == 3


def test_the_evaluation_harness_builds_and_opens_maps_through_the_survey(tmp_path):
    from dataclasses import dataclass

    from indoornav import strategies
    from indoornav.survey import save_site_map

    @dataclass
    class TW:
        id: str
        device: str
        path: object

        @property
        def recording(self):
            return read(self.path)

    corners = [L_PATH, [(9.0, 30.0), (20.0, 30.0), (20.0, 10.0)]]
    walks = [TW(f"w{i}", "synthetic phone", Walk(c).write_canonical(tmp_path / f"w{i}")) for i, c in enumerate(corners)]
    site = strategies.build_map(walks, None)
    assert [w["name"] for w in site.walks] == ["w0", "w1"] and site.mag_rp_count > 0
    p = tmp_path / "site.db"
    save_site_map(site, p)
    assert strategies.open_site_map(str(p)) == site
