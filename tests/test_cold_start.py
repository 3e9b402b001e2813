"""What a user gets first: `indoornav locate` without a strategy runs `pf` from nothing, on the shipped sample."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from indoornav import io
from indoornav.cli import main


@pytest.fixture(scope="module")
def ilc_site(sample_data, tmp_path_factory):
    logs = [str(p) for p in io.list_logs(sample_data / "ilc2020-site2-F2")]
    site = tmp_path_factory.mktemp("cold") / "site.db"
    assert main(["survey", *logs[:-1], "--out", str(site), "--quiet"]) == 0
    return site, logs[-1]


def test_locate_defaults_to_pf_from_nothing(ilc_site, tmp_path, capsys):
    site, held_out = ilc_site
    out = tmp_path / "t.csv"
    assert main(["locate", str(site), held_out, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("pf:"), err
    rows = list(csv.DictReader(out.open()))
    assert rows, "an estimate from the first scan on"
    cov = np.array([[float(r["cov_ee_m2"]), float(r["cov_nn_m2"])] for r in rows])
    xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows])
    assert np.all(np.isfinite(xy)) and np.all(cov > 0)
    # Nothing of the truth was given, so every truth point after the first estimate is scored.
    rec = io.read(held_out)
    after_first = int(np.count_nonzero(np.asarray(rec.truth_t_s) >= float(rows[0]["t_s"])))
    assert f"at {after_first} of {len(rec.truth_t_s)} truth points" in err, err


def test_smoothing_keeps_the_causal_run_and_gives_a_smoothed_one_beside_it(ilc_site):
    from indoornav import StrategyError, locate, survey

    site_path, held_out = ilc_site
    site, rec = survey.load_site_map(site_path), io.read(held_out)
    causal = locate(site, rec, "pf", init="none")
    both = locate(site, rec, "pf", init="none", smooth=True)
    assert causal.smoothed is None
    # The particle filter starts from one scan: its notes say so, not that a heading fit never came.
    assert any(n.startswith("start from WiFi at") for n in causal.notes), causal.notes
    assert not any("never fixed the heading" in n for n in causal.notes), causal.notes
    # Keeping the particles' past changes nothing causal.
    np.testing.assert_array_equal(both.x_m, causal.x_m)
    np.testing.assert_array_equal(both.t_s, causal.t_s)
    s = both.smoothed
    assert s.strategy == "pf-smooth" and any("smoothed offline" in n for n in s.notes)
    # The causal epochs, and before them the steps walked back from the filter's first estimate.
    k = len(s.t_s) - len(causal.t_s)
    assert k > 0 and any("dead-reckoned back" in n for n in s.notes), s.notes
    np.testing.assert_array_equal(s.t_s[k:], causal.t_s)
    assert set(s.kind[:k]) == {"step"} and np.all(np.diff(s.t_s[: k + 1]) > 0) and np.all(np.diff(s.t_s) >= 0)
    assert np.all(np.isfinite(s.x_m)) and np.all(np.isfinite(s.y_m))
    assert np.all(s.cov_xy_m2[:, 0, 1] == s.cov_xy_m2[:, 1, 0])
    assert np.all(np.linalg.det(s.cov_xy_m2) > 0)
    assert not np.array_equal(s.x_m, causal.x_m), "the backward pass moved the track"
    with pytest.raises(StrategyError, match="only strategy pf can be smoothed"):
        locate(site, rec, "dr+wifi", init="none", smooth=True)


def test_evaluate_smooth_scores_the_smoother_in_its_own_column(sample_data, tmp_path, capsys):
    import json

    from indoornav import strategies

    assert strategies.SMOOTHED_PF not in strategies.resolve("all"), "an offline strategy only when asked"
    out = tmp_path / "r.json"
    ds = str(sample_data / "ipin2023-floor0")
    args = ["evaluate", ds, "--protocol", "loo", "--strategies", "pf", "--smooth", "--init", "none", "--jobs", "2"]
    assert main([*args, "--json", str(out), "--no-progress"]) == 0
    s = json.loads(out.read_text())["strategies"]
    assert list(s) == ["pf", "pf-smooth"]
    # Measured on the shipped sample (4 walks, leave one out, nothing of the truth): the causal filter
    # 1.341 m, the smoother 0.793 m (p75 1.626 -> 0.724 m). Moved on purpose 2026-12-21 (causal 1.493 ->
    # 1.341, smoother 0.957 -> 0.793, its p75 0.937 -> 0.724): the WiFi likelihood at the site's scale, the
    # injection's reference read as a particle reads a scan, and the tempering of scans that disagree with
    # the cloud (docs/algorithms/cold-start.md, "A likelihood at the site's scale"). Moved again 2026-12-21
    # (causal 1.341 -> 1.559, smoother 0.793 -> 0.606, its p75 0.724 -> 0.743): the survey's compass is read
    # against the steps' own raw heading, and the IPIN sample's map now has a compass that the start
    # headings come from (docs/algorithms/cold-start.md, "The site's compass"; four walks: over the 20 walks
    # of the shared floor the causal mean falls, 2.585 -> 2.471 m).
    assert s["pf"]["overall"]["mean_m"] == pytest.approx(1.5591, abs=1e-3)
    assert s["pf-smooth"]["overall"]["mean_m"] == pytest.approx(0.6056, abs=1e-3)
    assert s["pf-smooth"]["overall"]["p75_m"] == pytest.approx(0.7429, abs=1e-3)
    assert s["pf-smooth"]["overall"]["coverage"] == 1.0
    capsys.readouterr()
    assert main(["evaluate", ds, "--protocol", "loo", "--strategies", "dr", "--smooth"]) != 0
    assert "--smooth smooths the particle filter: name pf among --strategies" in capsys.readouterr().err
