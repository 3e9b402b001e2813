"""AP localization (thesis 5.2.1) against truth on the real rtt-canteen data (6 APs at known positions),
and the loader of that dataset. Skips without ../shared/data.

The figures are those of docs/algorithms/ap-localization.md (`python -m indoornav.rtt_canteen DIR`); the
test pins them within a small tolerance so a change of the method shows up here first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from indoornav import rtt_canteen as rc

pytestmark = pytest.mark.shared_data

# (flag, error_m) per AP: all rows of both phones, and every 10th row (survey density).
EXPECTED = {
    1: {"AP1": ("ok", 4.00), "AP2": ("ok", 1.33), "AP3": ("degenerate_geometry", 7.88),
        "AP4": ("ok", 2.71), "AP5": ("degenerate_geometry", 28.76), "AP6": ("ok", 4.12)},
    10: {"AP1": ("ok", 3.97), "AP2": ("ok", 1.38), "AP3": ("degenerate_geometry", 7.81),
         "AP4": ("ok", 2.76), "AP5": ("degenerate_geometry", 28.54), "AP6": ("ok", 4.13)},
}


@pytest.fixture(scope="module")
def canteen(shared_data):
    root = shared_data / "rtt-canteen"
    if not root.is_dir():
        pytest.skip(f"{root} not found")
    return root, rc.load_logs(root)


def test_loader_reads_every_cleaned_file_and_the_true_aps(canteen):
    root, logs = canteen
    assert len(logs) == 16
    assert {l.phone for l in logs} == {"M1", "M2"} and sorted({l.circle for l in logs}) == [1, 2, 3, 4, 5, 6, 7, 9]
    assert sum(len(l) for l in logs) == 15091
    truth = rc.load_true_aps(root)
    assert truth["AP1"] == (-14.44, -11.03) and truth["AP3"] == (0.0, 0.0) and len(truth) == 6
    first = next(l for l in logs if l.circle == 1 and l.phone == "M1")
    # PROVENANCE.md's check: at t=0 of 1/113.csv the truth (-2.4, -14.43) is 12.51 m from AP1.
    assert tuple(first.xy_m[0]) == (-2.4, -14.43)
    assert first.true_distance_m[0, 0] == pytest.approx(12.5109, abs=1e-3)
    assert math.hypot(-2.4 + 14.44, -14.43 + 11.03) == pytest.approx(first.true_distance_m[0, 0], abs=1e-9)
    # Zero RSS means no reading and becomes NaN; readings are physical.
    r = np.concatenate([l.rss_dbm.ravel() for l in logs])
    assert np.nanmax(r) < 0 and np.nanmin(r) > -100 and np.isnan(r).sum() == 2848


@pytest.mark.parametrize("every", [1, 10])
def test_ap_localization_against_truth(canteen, every):
    root, logs = canteen
    rows = {r["ap"]: r for r in rc.evaluate_ap_localization(root, every, logs=logs)}
    for ap, (flag, err) in EXPECTED[every].items():
        r = rows[ap]
        assert r["flag"] == flag, (ap, r)
        assert r["error_m"] == pytest.approx(err, abs=0.3), (ap, r)
        assert math.isfinite(r["n"]) and math.isfinite(r["a_db"])
    ok = [r for r in rows.values() if r["flag"] == "ok"]
    assert np.mean([r["error_m"] for r in ok]) < 3.5
    # Thinning the survey tenfold hardly moves the estimates (the places are the same).
    assert all(r["readings"] < 2000 if every == 10 else r["readings"] > 14000 for r in rows.values())


def test_per_phone_fits_have_smaller_residuals(canteen):
    root, logs = canteen
    both = rc.evaluate_ap_localization(root, 1, logs=logs)
    m1 = rc.evaluate_ap_localization(root, 1, ("M1",), logs=logs)
    # One phone's RSS follows the model far better than two phones with different gains pooled.
    assert np.median([r["rss_residual_std_db"] for r in m1]) < np.median([r["rss_residual_std_db"] for r in both]) - 1.5
    assert {r["ap"]: r["flag"] for r in m1} == {ap: "ok" for ap in rc.AP_NAMES}
    table = rc.markdown_table(m1)
    assert table.count("\n") == 7 and "| AP5 |" in table
