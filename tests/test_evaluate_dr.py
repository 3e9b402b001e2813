"""The harness with the real strategy ``dr`` on the real recordings: its per-fold step-length training and its
scoring agree with running ``indoornav.pdr`` by hand and scoring with plain numpy."""

from __future__ import annotations

import json

import numpy as np
import pytest

from indoornav import io, pdr
from indoornav import strategies as S
from indoornav.cli import main
from indoornav.datasets import discover
from indoornav.evaluate import evaluate, to_json



def by_hand_loo(paths):
    """Leave one walk out by hand: fit the test device's model on the other walks, run dr, and take the error at
    every truth point after those of the given start pose (first point and 8 m heading chord), the estimate linearly interpolated to the truth time and
    held after the last step."""
    recs = [io.read(p) for p in paths]
    out = {}
    for k, rec in enumerate(recs):
        models = pdr.fit_step_models([r for j, r in enumerate(recs) if j != k])
        traj = pdr(rec, step_model=models.get(rec.device))["trajectory"]
        t, x, y = traj["t_s"], traj["x_m"], traj["y_m"]
        k0 = S.scored_from(rec, "truth", None)  # the start pose's points are given
        assert k0 >= 1
        tt, txy = rec.truth_t_s[k0:], rec.truth_xy_m[k0:]
        ex, ey = np.interp(tt, t, x), np.interp(tt, t, y)
        out[str(rec.path)] = np.hypot(ex - txy[:, 0], ey - txy[:, 1])
    return out


def check_against_hand(ds, result):
    hand = by_hand_loo([w.path for w in ds.walks])
    per_walk = {w["walk"]: w for w in result["strategies"]["dr"]["per_walk"]}
    for w in ds.walks:
        e = hand[str(w.path)]
        got = per_walk[w.id]
        assert got["error"] is None and got["n"] == e.size
        assert got["mean_m"] == pytest.approx(float(np.mean(e)), rel=1e-9)
        assert got["p75_m"] == pytest.approx(float(np.percentile(e, 75)), rel=1e-9)
        assert got["max_m"] == pytest.approx(float(np.max(e)), rel=1e-9)
    every = np.concatenate([hand[str(w.path)] for w in ds.walks])
    assert result["strategies"]["dr"]["overall"]["rms_m"] == pytest.approx(float(np.sqrt(np.mean(every**2))))


def test_dr_loo_on_the_shipped_sample_matches_a_hand_run(sample_data):
    ds = discover(sample_data / "ipin2023-floor0")
    result = to_json(evaluate(ds, "loo", ["dr"], jobs=2, progress=False))
    check_against_hand(ds, result)
    notes = result["strategies"]["dr"]["per_walk"][0]["notes"]
    assert notes[0] == "step model: linear fit (2-7) on 1 training walk(s) of samsung SM-A520F"


@pytest.mark.shared_data
def test_dr_loo_on_ipin_matches_a_hand_run(shared_data):
    ds = discover(shared_data / "ipin2023-floor0")
    result = to_json(evaluate(ds, "loo", ["dr"], jobs=2, progress=False))
    check_against_hand(ds, result)
    assert result["strategies"]["dr"]["overall"]["n"] == 220 and result["strategies"]["dr"]["overall"]["coverage"] == 1


@pytest.mark.shared_data
def test_dr_cross_device_uses_no_model_of_the_test_phone(shared_data, tmp_path):
    out = tmp_path / "cd.json"
    assert main(["evaluate", str(shared_data / "ipin2023-floor0"), "--protocol", "cross-device", "--strategies",
                 "dr", "--json", str(out), "--no-progress"]) == 0  # fmt: skip
    walks = json.loads(out.read_text())["strategies"]["dr"]["per_walk"]
    assert len(walks) == 20
    for w in walks:
        assert w["notes"][0].startswith("step model: default (no fit on the training walks for"), w["notes"][0]


def test_dr_with_wifi_init_starts_from_the_fold_map(sample_data, tmp_path):
    # With the fusion engine plugged in, dr from WiFi alone runs through the engine: the start comes from the
    # first WiFi fixes against the dead-reckoned track (docs/algorithms/fusion.md), on the fold's site map.
    out = tmp_path / "w.json"
    assert main(["evaluate", str(sample_data / "ipin2023-floor0"), "--protocol", "folds", "--strategies", "dr",
                 "--init", "wifi", "--json", str(out), "--no-progress"]) == 0  # fmt: skip
    result = json.loads(out.read_text())
    assert result["failures"] == []
    walks = result["strategies"]["dr"]["per_walk"]
    assert len(walks) == 4
    assert all(not any("start: the known pose" in n for n in w["notes"]) for w in walks)
    assert any(any(n.startswith("start from WiFi") for n in w["notes"]) for w in walks)
    assert result["strategies"]["dr"]["overall"]["coverage"] > 0.5
