"""The headline figures on the shared real data, pinned (docs/reports/fusion/README.md; the closing notes of the
issues give them). Each run is the harness's own (``indoornav evaluate``), restricted to the strategies the
figures are about so the test stays a few minutes.

A change that moves a figure on purpose updates its bound here, in the same commit, and says why in the
message. The bounds are tight: the engine is deterministic, so the only slack is for floating-point summation
order across platforms (1 mm on a mean).

Issue 16 (the WiFi error model, docs/algorithms/wifi-error-model.md) moved the structures' figures on purpose:
a WiFi fix whose survey says it is worse than 10 m now enters the filter with that larger sigma. Structure 2's
site2-F2 p75 3.5814 -> 3.5991 m (mean 2.5641 -> 2.5638), IPIN level 0 across phones 1.9577 / 1.9218 ->
1.9638 / 1.9035 m (mean 1.4314 -> 1.4242), from nothing 7.9984 -> 7.9997 m and 5.5979 / 4.2745 -> 5.6224 /
4.2949 m; magnetic fixes used on site2-F2 100 / 65 -> 103 / 68, still none more than 10 m off."""

from __future__ import annotations

from typing import Any

import pytest

from indoornav.datasets import discover
from indoornav.evaluate import evaluate, to_json

pytestmark = pytest.mark.shared_data

H = "dr+wifi+mm@dr+wifi"  # structure 2
G = "dr+wifi+mm@wifi"  # structure 1
PF = "pf"  # structure 3, the particle filter
PF_SMOOTH = "pf-smooth"  # its offline smoother (evaluate --smooth), scored apart
TOL_M = 1e-3


def run(shared_data, name: str, protocol: str, init: str, strategies: list[str]) -> dict[str, Any]:
    return to_json(evaluate(discover(shared_data / name), protocol, strategies, init=init, jobs=2, progress=False))


def p75_by_direction(result: dict[str, Any], strategy: str) -> dict[str, float]:
    return {fold: v["p75_m"] for fold, v in result["strategies"][strategy]["per_fold"].items()}


def used_mm_over_10m(result: dict[str, Any], strategy: str) -> tuple[int, int]:
    f = result["strategies"][strategy]["fixes"]["mm"]
    return f["used_over_10m"], f["used"]


@pytest.fixture(scope="module")
def ilc_truth(shared_data):
    return run(shared_data, "ilc2020-site2-F2", "loo", "truth", ["dr", H, G, PF])


@pytest.fixture(scope="module")
def ipin_truth(shared_data):
    return run(shared_data, "ipin2023-floor0", "cross-device", "truth", ["dr", H, G, PF])


def test_microsoft_site2_f2_leave_one_walk_out_from_the_known_start(ilc_truth):
    s = ilc_truth["strategies"]
    assert s[H]["overall"]["n"] == 193 and s[H]["overall"]["coverage"] == 1.0
    # 2.5641 -> 2.5638, p75 3.5814 -> 3.5991, G 2.5738 -> 2.5738: two changes that nearly cancel on this floor.
    # The epoch after a WiFi or magnetic update carries the measurement's time when it is later than the last
    # step (issue 15: a walker standing still is no longer scored against an estimate stamped at the last
    # step; alone it gave 2.5522 / 3.5514 / 2.5622), and the WiFi fix's sigma learned from the survey with
    # the bias tracking (issue 16; docs/algorithms/wifi-error-model.md).
    assert s[H]["overall"]["mean_m"] == pytest.approx(2.5638, abs=TOL_M)
    assert s[H]["overall"]["p75_m"] == pytest.approx(3.5991, abs=TOL_M)
    assert s["dr"]["overall"]["mean_m"] == pytest.approx(2.9007, abs=TOL_M)
    assert s[G]["overall"]["mean_m"] == pytest.approx(2.5738, abs=TOL_M)


def test_ipin_level_0_cross_device_from_the_known_start(ipin_truth):
    s = ipin_truth["strategies"]
    p75 = p75_by_direction(ipin_truth, H)
    # Moved by the epoch times after measurements too (issue 15): 1.9577 -> 1.9638, 1.9218 -> 1.9035,
    # mean 1.4314 -> 1.4242.
    assert p75["samsung SM-A520F -> samsung SM-G930F"] == pytest.approx(1.9638, abs=TOL_M)
    assert p75["samsung SM-G930F -> samsung SM-A520F"] == pytest.approx(1.9035, abs=TOL_M)
    assert s[H]["overall"]["mean_m"] == pytest.approx(1.4242, abs=TOL_M)
    dr = p75_by_direction(ipin_truth, "dr")
    assert max(dr.values()) == pytest.approx(3.4094, abs=TOL_M)


def test_pf_from_the_known_start(ilc_truth, ipin_truth):
    # Structure 3 handed the known pose (issue 15: at least as good as structure 2). Before 2026-12-21 the
    # scans carried a cloud that started at the truth away from it: site2-F2 6.53 m, IPIN level 0 1.73 m.
    # Now the WiFi likelihood is read at the site's own scale, the
    # injection's reference the way a particle reads a scan, and a run of scans that disagree with the cloud
    # is tempered (docs/algorithms/cold-start.md, "A likelihood at the site's scale"; 2.3296 / 1.7018 before
    # the tempering): site2-F2 better than structure 2; IPIN level 0 better by p75 in both directions, its
    # mean 3 % above structure 2's.
    # Moved 2026-12-21 by the survey's compass read against the steps' own raw heading (the particles drawn
    # from later scans take their headings from it; docs/algorithms/cold-start.md, "The site's compass"):
    # site2-F2 2.1632 -> 2.1890, p75 2.4938 -> 2.5208, within_95_ellipse 0.9741 -> 0.9793.
    # Moved 2026-12-21 by the unmapped likelihood that follows the scan's best match
    # (particle.use_match_quality_for_unmapped; docs/algorithms/cold-start.md, "An unmapped place as likely
    # as the scan's match says"): mean 2.1890 -> 2.1190, p75 2.5208 -> 2.6200, within_95_ellipse 0.9793 ->
    # 0.9896. IPIN level 0 does not move: its survey has no unmapped scans.
    ilc = ilc_truth["strategies"]
    assert ilc[PF]["overall"]["n"] == 193 and ilc[PF]["overall"]["coverage"] == 1.0
    assert ilc[PF]["overall"]["mean_m"] == pytest.approx(2.1190, abs=TOL_M)
    assert ilc[PF]["overall"]["p75_m"] == pytest.approx(2.6200, abs=TOL_M)
    assert ilc[PF]["overall"]["mean_m"] < ilc[H]["overall"]["mean_m"]
    assert ilc[PF]["overall"]["within_95_ellipse"] == pytest.approx(0.9896, abs=1e-3)
    # How wide (2026-12-22, the median NEES; honest 1.386): the cloud's covariance is too wide, its sigmas
    # about twice the errors; structure 2's too narrow (within 95 % 0.668).
    assert ilc[PF]["overall"]["median_nees"] == pytest.approx(0.3919, abs=1e-3)
    assert ilc[H]["overall"]["median_nees"] == pytest.approx(3.2295, abs=1e-3)
    # IPIN level 0 with the same compass change: mean 1.4677 -> 1.4797, p75 1.8464 / 1.2972 -> 1.8460 /
    # 1.2020 (the map of the other IPIN walks now has a compass).
    ipin = ipin_truth["strategies"][PF]["overall"]
    assert ipin["mean_m"] == pytest.approx(1.4797, abs=TOL_M)
    p75, p75_h = p75_by_direction(ipin_truth, PF), p75_by_direction(ipin_truth, H)
    assert p75["samsung SM-A520F -> samsung SM-G930F"] == pytest.approx(1.8460, abs=TOL_M)
    assert p75["samsung SM-G930F -> samsung SM-A520F"] == pytest.approx(1.2020, abs=TOL_M)
    assert all(p75[d] < p75_h[d] for d in p75)
    assert ipin["within_95_ellipse"] == pytest.approx(1.0, abs=1e-3)
    # Every point inside: the median NEES says by how much too wide, sigmas about four times the errors
    # (structure 2 is near honest, 0.954; within 95 % 0.927).
    assert ipin["median_nees"] == pytest.approx(0.0865, abs=1e-3)
    assert ipin_truth["strategies"][H]["overall"]["median_nees"] == pytest.approx(0.9537, abs=1e-3)


def test_no_magnetic_fix_the_structures_use_is_more_than_10_m_off(ilc_truth, ipin_truth):
    counts = [used_mm_over_10m(r, s) for r in (ilc_truth, ipin_truth) for s in (H, G)]
    assert counts == [(0, 103), (0, 68), (0, 404), (0, 404)]


@pytest.fixture(scope="module")
def ilc_none(shared_data):
    return run(shared_data, "ilc2020-site2-F2", "loo", "none", [H, PF, PF_SMOOTH])


@pytest.fixture(scope="module")
def ipin_none(shared_data):
    return run(shared_data, "ipin2023-floor0", "cross-device", "none", [H, PF, PF_SMOOTH])


def test_microsoft_site2_f2_leave_one_walk_out_from_nothing(ilc_none):
    s = ilc_none["strategies"]
    # 7.9984 -> 7.9997: the epoch times after measurements (issue 15).
    assert s[H]["overall"]["mean_m"] == pytest.approx(7.9997, abs=TOL_M)
    # Structure 3 from nothing (issue 15): about structure 2's mean, but settled sooner.
    # Moved on purpose 2026-12-21 by the WiFi likelihood at the site's scale, the injection's reference
    # read as a particle reads a scan, and the tempering of scans that disagree with the cloud
    # (docs/algorithms/cold-start.md; with a known start 6.53 -> 2.16 m): mean 8.0903 -> 6.7506, p75
    # 8.7086 -> 5.7518, within_95_ellipse 0.884 -> 0.916, settled after 10 s 0.5122 -> 0.5610 (without the
    # tempering 8.3641 / 7.0002 / 0.892 / 0.5366). Before that, 0.748 -> 0.884: the reported covariance mixes in the newest scan's
    # view as far as the cloud explains the scans worse than a cloud at the true place
    # (particle.use_scan_in_covariance; positions unchanged).
    # Moved 2026-12-21 by the survey's compass read against the steps' own raw heading (docs/algorithms/
    # cold-start.md, "The site's compass"): mean 6.7506 -> 7.6667, p75 5.7518 -> 6.2889, within_95_ellipse
    # 0.916 -> 0.900, settled after 10 s unchanged. Over three seeds the mean is 7.395 -> 7.864 m and the
    # p75 6.259 -> 6.328 m; the one walk wrong under every seed (5dd3792527) is most of it
    # (scripts/seed_spread.py).
    # Moved 2026-12-21 by the unmapped likelihood that follows the scan's best match (a scan that matches
    # every RP poorly was likely taken off the survey; docs/algorithms/cold-start.md): mean 7.6667 -> 6.6455,
    # p75 6.2889 -> 5.5995, within_95_ellipse 0.900 -> 0.916, settled after 10 s 0.5610 -> 0.5122. Over
    # three seeds the mean is 7.864 -> 7.229 m, the p75 6.328 -> 5.912 m; 5dd3792527 80.2 -> 65.9 m.
    assert s[PF]["overall"]["mean_m"] == pytest.approx(6.6455, abs=TOL_M)
    assert s[PF]["overall"]["p75_m"] == pytest.approx(5.5995, abs=TOL_M)
    assert s[PF]["overall"]["within_95_ellipse"] == pytest.approx(0.916, abs=1e-3)
    # The median NEES (2026-12-22): the middle of the errors sits well inside the ellipse, sigmas about 1.8
    # times the errors, while the tail (the walks in the wrong place) keeps 8 % of the points outside.
    assert s[PF]["overall"]["median_nees"] == pytest.approx(0.4266, abs=1e-3)
    assert s[H]["overall"]["median_nees"] == pytest.approx(1.1810, abs=1e-3)
    assert s[PF]["overall"]["settled_share"]["10s"] == pytest.approx(0.5122, abs=1e-3)
    assert s[H]["overall"]["settled_share"]["10s"] == pytest.approx(0.2683, abs=1e-3)
    # The offline smoother (issue 15, item 5): the same run, every position given the whole walk, and the
    # steps before the filter's first estimate walked back from it (coverage 0.81 -> 0.98).
    # 2026-12-21 (the likelihood at the site's scale, the tempering): mean 6.1806 -> 4.1479, p75 7.6084 ->
    # 4.9286, within_95_ellipse 0.8940 -> 0.9404. With the compass change: mean 4.1479 -> 6.3376, p75
    # 4.9286 -> 4.7534, within_95_ellipse 0.9404 -> 0.9272 (the walk 5dd3792527 again: its whole lineage is
    # in the wrong place, so the smoother cannot mend it). With the unmapped likelihood that follows the
    # match: mean 6.3376 -> 4.7927, p75 4.7534 -> 5.1683, within_95_ellipse 0.9272 -> 0.9470.
    sm = s[PF_SMOOTH]["overall"]
    assert sm["mean_m"] == pytest.approx(4.7927, abs=TOL_M)
    assert sm["p75_m"] == pytest.approx(5.1683, abs=TOL_M)
    # 0.8013 -> 0.8940 before: the smoothed covariance is never below the causal one, which includes the scan.
    assert sm["within_95_ellipse"] == pytest.approx(0.9470, abs=1e-3)
    assert sm["coverage"] == pytest.approx(0.9805, abs=1e-3)


def test_ipin_level_0_cross_device_from_nothing(ipin_none):
    p75 = p75_by_direction(ipin_none, H)
    # 5.5979 -> 5.6224 and 4.2745 -> 4.2949: the epoch times after measurements (issue 15).
    assert p75["samsung SM-A520F -> samsung SM-G930F"] == pytest.approx(5.6224, abs=TOL_M)
    assert p75["samsung SM-G930F -> samsung SM-A520F"] == pytest.approx(4.2949, abs=TOL_M)
    # Moved on purpose 2026-12-21 (the likelihood at the site's scale, the injection's reference read as a
    # particle reads a scan, the tempering of scans that disagree with the cloud): p75 3.4770 / 2.5597 ->
    # 3.4093 / 2.5475, mean 2.6879 -> 2.5851, within_95_ellipse 0.9714 -> 0.9464 (0.9036 -> 0.9714 before,
    # by particle.use_scan_in_covariance).
    # Moved again 2026-12-21 by the survey's compass read against the steps' own raw heading: the map of
    # the other IPIN walks has a compass now, and the start headings come from it (docs/algorithms/
    # cold-start.md, "The site's compass"). Mean 2.5851 -> 2.4705, p75 3.4093 / 2.5475 -> 3.8494 / 2.6120,
    # within_95_ellipse 0.9464 -> 0.9500. This seed's worse direction is worse; over three seeds (configured,
    # 1, 2) the mean falls on every one (2.633 -> 2.504 m) and the p75s too (worse direction 3.409 / 3.963 /
    # 3.895 -> 3.849 / 3.430 / 3.829, the other 2.548 / 2.422 / 2.626 -> 2.612 / 2.478 / 2.373).
    pf = p75_by_direction(ipin_none, PF)
    assert pf["samsung SM-A520F -> samsung SM-G930F"] == pytest.approx(3.8494, abs=TOL_M)
    assert pf["samsung SM-G930F -> samsung SM-A520F"] == pytest.approx(2.6120, abs=TOL_M)
    o = ipin_none["strategies"][PF]["overall"]
    assert o["mean_m"] == pytest.approx(2.4705, abs=TOL_M) and o["coverage"] == 1.0
    assert o["within_95_ellipse"] == pytest.approx(0.9500, abs=1e-3)
    # The median NEES (2026-12-22): 95 % inside, yet sigmas about 2.4 times the errors at the median; the
    # points outside are the first minute's.
    assert o["median_nees"] == pytest.approx(0.2373, abs=1e-3)
    assert ipin_none["strategies"][H]["overall"]["median_nees"] == pytest.approx(2.1240, abs=1e-3)
    # The offline smoother: p75 3.4093 / 2.5475 -> 2.4612 / 1.3289 m, mean 2.5851 -> 1.7016 m (2026-12-21;
    # before 2.9726 / 1.4526, mean 2.0999). With the compass: p75 3.0184 / 1.1841, mean 1.5635.
    sm = p75_by_direction(ipin_none, PF_SMOOTH)
    assert sm["samsung SM-A520F -> samsung SM-G930F"] == pytest.approx(3.0184, abs=TOL_M)
    assert sm["samsung SM-G930F -> samsung SM-A520F"] == pytest.approx(1.1841, abs=TOL_M)
    o = ipin_none["strategies"][PF_SMOOTH]["overall"]
    assert o["mean_m"] == pytest.approx(1.5635, abs=TOL_M)
    # 0.9679 -> 0.9571 (2026-12-21) -> 0.9607 (the compass); the causal covariance it never goes below
    # includes the scan.
    assert o["within_95_ellipse"] == pytest.approx(0.9607, abs=1e-3)
