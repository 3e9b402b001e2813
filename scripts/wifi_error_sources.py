#!/usr/bin/env python3
"""Where the error of single-scan WiFi fixes comes from, per floor: one factor at a time, measured.

Every floor of ``wifi_floor_common.FLOORS`` is surveyed once (``indoornav.survey.build_site_map`` over all of
its walks; a walk's WiFi RPs depend on that walk alone, which the script checks on one fold). The RPs are the
scans at their walk-survey positions, and they are also the test scans: a case (floor and protocol) locates
every RP of a test walk against the RPs of the fold's training walks only (leave one walk out: every other
walk; cross-device on IPIN: the other phone's walks). The truth of a scan is the survey labelling at the
scan's time (straight lines between waypoints, walked at the detected steps), the same labelling that places
the RPs; every scan of every walk is scored, not only the truth points.

The reference is plain weighted kNN: k = 4, weights 1/d, the Euclidean distance (2-2) over the APs of the scan
and the RP that the fold's map knows, -100 dBm where one side did not hear an AP, no threshold and no
quality control (what ``scripts/wifi_floors.py`` calls ``knn-plain``, here at every scan). Each factor is
one change to that reference; the table gives the mean error (m) of the fixes with the factor as it is and
with it removed or controlled:

- lag: the readings of a Microsoft scan are older than its delivery time (``row_last_seen_s``); the fix
  against the truth at the delivery time, at the readings' median or mean last-seen time, and with the map
  relabelled at those times too (an engine would then move the fix forward by dead reckoning over the lag,
  which keeps its error). A constant shift ``delta`` of map and truth for every floor (IPIN scans carry no
  per-reading time), and the reader's stale-entry cut (2.5 s) against keeping older cached entries;
- virtual APs: BSSIDs of one radio (same band, and the same first five bytes, the same last five bytes or
  all but the last nibble) merged by the max or the mean of their readings, and merged only where two
  members read alike in the survey;
- device offset: each test walk's RSS offset against its fold's map as the truth tells it (median over the
  walk of scan minus the RP nearest to the truth), removed: what a perfect offset estimate would give;
- band: 2.4 GHz only, 5 GHz only, both;
- RSS levels: the weakest readings per device, and a threshold -85/-90/-95/-100 dBm with the missing value
  5 dB below it (the engine's convention) or at -100 dBm;
- coverage: the error binned by the distance from the truth to the nearest RP of the fold's map;
- k = 1..10;
- AP weights from the survey's own repeatability (RPs of different walks within 2 m: the RSS spread of each
  AP, and how often an AP heard at one is heard at the other), and a probabilistic distance (Gaussian
  log-likelihood per AP, an AP heard on one side only costing the log-probability that the other side read it
  below the detection level): prototypes in numpy, not engine code;
- a radio map densified along the survey paths (RSS interpolated between consecutive scans of a walk, at
  the walk-survey position of the interpolated time, every metre).

For context the engine's single-scan ``wifi`` (``WifiLocator``, defaults, no PDR links) runs on the same scans
and maps: its accepted share and mean error, and plain kNN's mean on the same accepted scans.

    python scripts/wifi_error_sources.py [--floors site1-F1,...] [--quick] [--data DIR]
        [--json OUT.json] [--out OUT.md]
    python scripts/wifi_error_sources.py --tables-from OUT.json     (the tables of an earlier run)

``--quick``: the four small floors of ``wifi_floors.py --quick``. No random numbers are drawn; the output is
the same on every run. All floors take about ten minutes on two cores (9 measured).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree
from scipy.special import log_ndtr

sys.path.insert(0, str(Path(__file__).resolve().parent))

import wifi_floor_common as common  # noqa: E402

import indoornav.io as nio  # noqa: E402
from indoornav import _core, survey  # noqa: E402
from indoornav._core import Config, RadioMap, WifiLocator  # noqa: E402

#: The reference: plain kNN as scripts/wifi_floors.py runs it.
REF_K = 4
REF_FILL_DBM = -100.0
K_MAX = 10
#: Pairs of RPs from different walks this close measure how repeatable each AP is.
PAIR_RADIUS_M = 2.0
#: Prior weight (in pairs) pulling each AP's repeatability towards the pooled value.
STABILITY_PRIOR_PAIRS = 5.0
#: Probabilistic distance: RSS noise per AP and the floor on the probability of missing an AP.
PROB_SIGMA_DB = 6.0
PROB_MIN_MISS_P = 0.01
#: The detection level of the probabilistic distance: this percentile of the fold map's readings.
PROB_DETECTION_PERCENTILE = 1.0
#: Densified map: one interpolated RP per this many metres between consecutive scans at most this far apart.
DENSIFY_SPACING_M = 1.0
DENSIFY_MAX_GAP_S = 6.0
#: Shifts of map and truth in time, seconds earlier than the delivery time (negative: later).
SHIFTS_S = (-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0)
#: The reader accepts at most 600 s: that keeps every cached entry of these walks.
STALE_THRESHOLDS_S = (1.5, 2.5, 5.0, 600.0)
THRESHOLDS_DBM = (-85.0, -90.0, -95.0, -100.0)
NEAREST_RP_BINS_M = (0.0, 2.0, 5.0, 10.0, math.inf)
#: A test scan is covered by the map when an RP of the fold's map lies this close to its truth.
COVERED_M = 5.0
BAND_5GHZ_MIN_MHZ = 4900.0


# --------------------------------------------------------------------------------------------------------------
# Floor data: the survey's RPs with everything the factors need.


@dataclass
class FloorData:
    floor: common.Floor
    walk_names: list[str]
    walk_device: list[str]
    rp_walk: np.ndarray  # (n,) index into walk_names
    rp_t_s: np.ndarray
    rp_xy_m: np.ndarray  # (n, 2) walk-survey position at the delivery time
    rss_dbm: np.ndarray  # (n, n_ap), NaN where not heard
    ap_bssid: list[str]
    ap_freq_mhz: np.ndarray
    seen_median_t_s: np.ndarray  # (n,) NaN without per-reading times
    seen_mean_t_s: np.ndarray
    recordings: list[Any]
    steps: list[dict[str, np.ndarray]]
    config: Config
    labelling_residual_rms_m: list[float] = field(default_factory=list)  # per walk, from the survey
    notes: list[str] = field(default_factory=list)

    @property
    def rp_device(self) -> np.ndarray:
        return np.array([self.walk_device[w] for w in self.rp_walk])

    def label(self, walk: int, t_s: np.ndarray) -> np.ndarray:
        """Walk-survey positions of one walk at ``t_s`` (NaN outside the labelled span)."""
        st = self.steps[walk]
        out = survey.label_walk(self.recordings[walk], st["t_s"], st["heading_rad"], st["length_m"],
                                t_s=np.asarray(t_s, dtype=float), config=self.config)
        return np.column_stack([out["x_m"], out["y_m"]])

    def labels_at(self, t_s: np.ndarray) -> np.ndarray:
        """Positions of every RP's walk at the per-RP times ``t_s``."""
        xy = np.full((len(t_s), 2), np.nan)
        for w in range(len(self.walk_names)):
            rows = np.flatnonzero(self.rp_walk == w)
            if rows.size:
                xy[rows] = self.label(w, t_s[rows])
        return xy


def _scan_times(rec: Any) -> dict[float, tuple[float, float]]:
    """Per scan time, the median and mean last-seen time of its readings (absent when the log has none)."""
    w = rec.wifi
    seen = np.asarray(w["row_last_seen_s"], dtype=float)
    out: dict[float, tuple[float, float]] = {}
    if seen.size == 0 or not np.isfinite(seen).any():
        return out
    for s, t in enumerate(w["scan_t_s"]):
        v = seen[w["row_scan"] == s]
        v = v[np.isfinite(v)]
        if v.size:
            out[float(t)] = (float(np.median(v)), float(np.mean(v)))
    return out


def load_floor(floor: common.Floor, ds: Any, config: Config, recordings: Optional[list[Any]] = None,
               steps: Optional[list[dict]] = None) -> FloorData:
    """Reads every walk, surveys them all into one map and lays its WiFi RPs out densely."""
    recs = recordings if recordings is not None else [nio.read(w.path, config=config) for w in ds.walks]
    site = survey.build_site_map(recs, config=config, localize_aps=False)
    by_path = {str(r.path): i for i, r in enumerate(recs)}
    walk_rec = [by_path[str(w["source_path"])] for w in site.walks]
    recs = [recs[i] for i in walk_rec]
    if steps is None:
        steps = [_core.mag_survey_steps(r, config) for r in recs]
    w = site.wifi
    n, n_ap = len(w["x_m"]), len(site.aps["bssid"])
    rss = np.full((n, n_ap), np.nan)
    rss[w["row_rp"], w["row_ap"]] = w["row_rss_dbm"]
    rp_walk = np.asarray(w["walk"], dtype=np.int64)
    t = np.asarray(w["t_s"], dtype=float)
    med, mean = np.full(n, np.nan), np.full(n, np.nan)
    for k, rec in enumerate(recs):
        times = _scan_times(rec)
        for i in np.flatnonzero(rp_walk == k):
            if float(t[i]) in times:
                med[i], mean[i] = times[float(t[i])]
    data = FloorData(
        floor, [wk["name"] for wk in site.walks], [wk["device"] for wk in site.walks], rp_walk, t,
        np.column_stack([w["x_m"], w["y_m"]]), rss, [str(b) for b in site.aps["bssid"]],
        np.asarray(site.aps["freq_mhz"], dtype=float), med, mean, recs, steps, config,
        [float(wk["labelling_residual_rms_m"]) for wk in site.walks],
    )
    # The labelling this script calls must place the RPs where the survey did.
    check = data.labels_at(t)
    gap = np.nanmax(np.hypot(*(check - data.rp_xy_m).T)) if n else 0.0
    if not gap < 1e-6:
        data.notes.append(f"relabelling differs from the survey's RPs by up to {gap:.3g} m")
    return data


def check_walks_independent(data: FloorData, held_out: int = 0) -> bool:
    """The map of all walks but one holds exactly the full map's RPs of the other walks (so a fold's map is a
    subset of the full map): positions, times and readings."""
    recs = [r for i, r in enumerate(data.recordings) if i != held_out]
    site = survey.build_site_map(recs, config=data.config, localize_aps=False)
    w = site.wifi
    mine = np.flatnonzero(data.rp_walk != held_out)
    if len(w["x_m"]) != mine.size:
        return False
    ok = np.allclose(w["t_s"], data.rp_t_s[mine]) and np.allclose(w["x_m"], data.rp_xy_m[mine, 0])
    ok = ok and np.allclose(w["y_m"], data.rp_xy_m[mine, 1])
    col = {b: i for i, b in enumerate(data.ap_bssid)}
    full_cols = np.array([col[str(b)] for b in site.aps["bssid"]])
    rss = np.full((mine.size, len(data.ap_bssid)), np.nan)
    rss[w["row_rp"], full_cols[w["row_ap"]]] = w["row_rss_dbm"]
    return bool(ok and np.array_equal(np.isnan(rss), np.isnan(data.rss_dbm[mine]))
                and np.allclose(np.nan_to_num(rss), np.nan_to_num(data.rss_dbm[mine])))


# --------------------------------------------------------------------------------------------------------------
# Folds and the distance machinery.


@dataclass
class Case:
    """One protocol on one floor: groups of test RPs, each with the mask of the RPs its map may use."""

    name: str
    protocol: str
    groups: list[tuple[np.ndarray, np.ndarray]]  # (test rows, allowed map rows)

    @property
    def test_rows(self) -> np.ndarray:
        return np.concatenate([g[0] for g in self.groups]) if self.groups else np.zeros(0, dtype=np.int64)


def make_case(data: FloorData, protocol: str, map_walk: Optional[np.ndarray] = None,
              map_device: Optional[np.ndarray] = None) -> Case:
    """Folds by walk identity (``loo``) or by device (``cross-device``) over the map's rows (the RPs
    themselves unless a densified map is given with its own walk and device per row)."""
    rp_walk = data.rp_walk
    rp_dev = data.rp_device
    m_walk = rp_walk if map_walk is None else map_walk
    m_dev = rp_dev if map_device is None else map_device
    groups = []
    if protocol == "loo":
        for w in range(len(data.walk_names)):
            rows = np.flatnonzero(rp_walk == w)
            if rows.size:
                groups.append((rows, m_walk != w))
    else:
        for d in sorted(set(data.walk_device)):
            rows = np.flatnonzero(rp_dev == d)
            if rows.size:
                groups.append((rows, m_dev != d))
    return Case(f"{data.floor.name} {protocol}", protocol, groups)


Penalty = Callable[[np.ndarray], np.ndarray]


def euclid_penalty(fill_dbm: float) -> Penalty:
    """An AP heard at v on one side only counts as heard at the fill value on the other (2-2 over the union)."""
    return lambda v: (v - fill_dbm) ** 2


def prob_penalty(detect_dbm: float, sigma_db: float = PROB_SIGMA_DB, min_p: float = PROB_MIN_MISS_P) -> Penalty:
    """-2 sigma^2 log P(the other side read below the detection level | its mean is v), so that an AP heard on
    both sides costs (q - r)^2 as in the Euclidean distance and the two add up like a log-likelihood."""
    log_min = math.log(min_p)
    return lambda v: -2.0 * sigma_db**2 * np.maximum(log_ndtr((detect_dbm - v) / sigma_db), log_min)


def distances(q: np.ndarray, r: np.ndarray, case: Case, penalty: Penalty,
              weights: Optional[Callable[[int], np.ndarray]] = None) -> np.ndarray:
    """Squared fingerprint distances (n_q_all, n_r), +inf outside each group's map. ``q`` and ``r`` are RSS
    matrices over the same AP columns with NaN where not heard. Per AP: heard on both sides (q - r)^2, on one
    side only ``penalty(v)``, on neither 0; each AP weighted by ``weights(group)`` (default 1), and APs no RP
    of the group's map heard are left out (the map does not know them)."""
    hq, hr = ~np.isnan(q), ~np.isnan(r)
    q0, r0 = np.where(hq, q, 0.0), np.where(hr, r, 0.0)
    pq = np.where(hq, penalty(q0), 0.0)
    pr = np.where(hr, penalty(r0), 0.0)
    # (q-r)^2 = (q^2 - Pq) + (r^2 - Pr) - 2qr + Pq + Pr on the APs both heard; the rest is Pq or Pr alone.
    bt1 = np.ascontiguousarray(hr.T, dtype=float)
    bt2 = np.ascontiguousarray((r0**2 - pr).T * hr.T)
    bt3 = np.ascontiguousarray(r0.T)
    d = np.full((q.shape[0], r.shape[0]), np.inf)
    for g, (rows, allowed) in enumerate(case.groups):
        known = hr[allowed].any(axis=0).astype(float)
        w = known if weights is None else known * weights(g)
        hg = hq[rows]
        s1 = sp.csr_matrix(np.where(hg, q0[rows] ** 2 - pq[rows], 0.0) * w)
        s2 = sp.csr_matrix(hg * w)
        s3 = sp.csr_matrix(-2.0 * q0[rows] * w)
        dg = s1 @ bt1 + s2 @ bt2 + s3 @ bt3 + (pq[rows] @ w)[:, None] + (pr @ w)[None, :]
        dg = np.maximum(dg, 0.0)
        dg[:, ~allowed] = np.inf
        dg[(hg * (w > 0)).sum(axis=1) == 0] = np.inf  # no AP the map knows: no fix
        d[rows] = dg
    return d


@dataclass
class Neighbours:
    idx: np.ndarray  # (n, K_MAX) nearest first
    dist: np.ndarray  # (n, K_MAX) sqrt of the squared distance, inf where none
    valid: np.ndarray  # (n,) a fix exists

    def position(self, rp_xy_m: np.ndarray, k: int = REF_K) -> np.ndarray:
        """The 1/d weighted mean of the k nearest (2-3); an RP at distance 0 is the position (several: mean)."""
        idx, dist = self.idx[:, :k], self.dist[:, :k]
        finite = np.isfinite(dist)
        zero = finite & (dist == 0)
        w = np.where(finite, 1.0 / np.where(dist > 0, dist, 1.0), 0.0)
        w = np.where(zero.any(axis=1, keepdims=True), zero.astype(float), w)
        p = rp_xy_m[idx]
        s = w.sum(axis=1)
        out = np.full((idx.shape[0], 2), np.nan)
        ok = self.valid & (s > 0)
        out[ok] = (w[ok, :, None] * p[ok]).sum(axis=1) / s[ok, None]
        return out


def neighbours(d2: np.ndarray, rows: np.ndarray, k: int = K_MAX) -> Neighbours:
    d = d2[rows]
    k = min(k, d.shape[1])
    part = np.argpartition(d, k - 1, axis=1)[:, :k]
    order = np.argsort(np.take_along_axis(d, part, axis=1), axis=1, kind="stable")
    idx = np.take_along_axis(part, order, axis=1)
    dist = np.sqrt(np.take_along_axis(d, idx, axis=1))
    return Neighbours(idx, dist, np.isfinite(dist[:, 0]))


def errors_m(est_xy: np.ndarray, truth_xy: np.ndarray) -> np.ndarray:
    return np.hypot(est_xy[:, 0] - truth_xy[:, 0], est_xy[:, 1] - truth_xy[:, 1])


def summ(e: np.ndarray, total: Optional[int] = None) -> dict[str, Any]:
    """Mean and p75 of the finite errors, their count, and the share of scans with a fix when ``total`` is
    given."""
    e = np.asarray(e, dtype=float)
    e = e[np.isfinite(e)]
    out: dict[str, Any] = {"n": int(e.size)}
    out["mean_m"] = float(e.mean()) if e.size else None
    out["p75_m"] = float(np.percentile(e, 75)) if e.size else None
    if total is not None:
        out["fix_share"] = e.size / total if total else None
    return out


# --------------------------------------------------------------------------------------------------------------
# Factors.


def virtual_ap_groups(bssids: Sequence[str], freq_mhz: np.ndarray) -> tuple[np.ndarray, dict[str, int]]:
    """Group id per AP: BSSIDs on one band sharing the first five bytes, the last five bytes or all but the
    last nibble (union of the three rules), and how many BSSIDs each rule alone would join."""
    n = len(bssids)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    band = np.where(freq_mhz >= BAND_5GHZ_MIN_MHZ, 5, 2)
    counts = {}
    rules = {
        "first5": lambda b: b[:14],
        "last5": lambda b: b[3:],
        "nibble": lambda b: b[:16],
    }
    for rule, key in rules.items():
        seen: dict[tuple, int] = {}
        joined = set()
        for i, b in enumerate(bssids):
            k = (key(b.lower()), int(band[i]))
            j = seen.setdefault(k, i)
            if j != i:
                joined.update((i, j))
                parent[find(i)] = find(j)
        counts[rule] = len(joined)
    roots = np.array([find(i) for i in range(n)])
    _, gid = np.unique(roots, return_inverse=True)
    return gid, counts


def validated_groups(rss: np.ndarray, gid: np.ndarray, min_scans: int = 5, max_median_db: float = 2.0,
                     max_p90_db: float = 5.0) -> tuple[np.ndarray, dict[str, Any]]:
    """Splits the candidate groups: two members stay joined only when the survey heard them together in at
    least ``min_scans`` scans and they read alike there (median |difference| at most ``max_median_db``, 90th
    percentile at most ``max_p90_db``), as two BSSIDs of one radio should. Uses readings only, no positions."""
    n = gid.size
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    pairs, alike = 0, 0
    for g in np.flatnonzero(np.bincount(gid) > 1):
        cols = np.flatnonzero(gid == g)
        for i, a in enumerate(cols):
            for b in cols[i + 1:]:
                d = np.abs(rss[:, a] - rss[:, b])
                d = d[np.isfinite(d)]
                if d.size < min_scans:
                    continue
                pairs += 1
                if np.median(d) <= max_median_db and np.percentile(d, 90) <= max_p90_db:
                    alike += 1
                    parent[find(int(a))] = find(int(b))
    roots = np.array([find(i) for i in range(n)])
    _, out = np.unique(roots, return_inverse=True)
    return out, {"pairs_co_heard": pairs, "pairs_read_alike": alike, "groups": int(out.max()) + 1 if n else 0}


def merge_columns(rss: np.ndarray, gid: np.ndarray, how: str) -> np.ndarray:
    """RSS per group: the max or the mean of the members heard (NaN when none was)."""
    n_g = int(gid.max()) + 1 if gid.size else 0
    out = np.full((rss.shape[0], n_g), np.nan)
    order = np.argsort(gid, kind="stable")
    bounds = np.searchsorted(gid[order], np.arange(n_g + 1))
    for g in range(n_g):
        cols = order[bounds[g]:bounds[g + 1]]
        block = rss[:, cols]
        if cols.size == 1:
            out[:, g] = block[:, 0]
            continue
        heard = ~np.isnan(block)
        any_heard = heard.any(axis=1)
        if how == "max":
            out[any_heard, g] = np.max(np.where(heard, block, -np.inf)[any_heard], axis=1)
        else:
            out[any_heard, g] = np.sum(np.where(heard, block, 0.0)[any_heard], axis=1) / heard[any_heard].sum(axis=1)
    return out


def group_rss_spread_db(rss: np.ndarray, gid: np.ndarray) -> Optional[float]:
    """Median absolute RSS difference between two members of a group heard in the same scan."""
    diffs = []
    order = np.argsort(gid, kind="stable")
    bounds = np.searchsorted(gid[order], np.arange(int(gid.max()) + 2 if gid.size else 1))
    for g in range(len(bounds) - 1):
        cols = order[bounds[g]:bounds[g + 1]]
        if cols.size < 2:
            continue
        block = rss[:, cols]
        a, b = block[:, 0][:, None], block[:, 1:]
        d = np.abs(a - b)
        diffs.append(d[np.isfinite(d)])
    v = np.concatenate(diffs) if diffs else np.zeros(0)
    return float(np.median(v)) if v.size else None


def stability_weights(data: FloorData, case: Case, rss: np.ndarray) -> dict[str, Callable[[int], np.ndarray]]:
    """Per group, AP weights from the repeatability of the group's map: over pairs of its RPs from different
    walks within PAIR_RADIUS_M, the RSS spread of each AP heard at both (weight 1 / sigma^2) and the share of
    pairs where an AP heard at one is heard at the other (weight p). Both shrunk towards the pooled value by
    STABILITY_PRIOR_PAIRS pairs and scaled to a pooled value of 1."""
    tree = cKDTree(data.rp_xy_m)
    pairs = np.array(sorted(tree.query_pairs(PAIR_RADIUS_M)), dtype=np.int64).reshape(-1, 2)
    pairs = pairs[data.rp_walk[pairs[:, 0]] != data.rp_walk[pairs[:, 1]]]
    heard = ~np.isnan(rss)
    n_ap = rss.shape[1]
    n_walk = len(data.walk_names)
    # Per walk, the sums over the pairs touching it (a pair touches two walks); the sums of a map are the
    # total less what the held-out walks touch (loo), or those of its device's pairs (cross-device).
    per_walk = np.zeros((n_walk, 3, n_ap))
    dev = data.rp_device
    devs = sorted(set(data.walk_device))
    per_dev_pair = {(a, b): np.zeros((3, n_ap)) for a in devs for b in devs}
    for lo in range(0, len(pairs), 500):
        p = pairs[lo:lo + 500]
        ha, hb = heard[p[:, 0]], heard[p[:, 1]]
        both = ha & hb
        one = ha ^ hb
        sq = np.where(both, (np.nan_to_num(rss[p[:, 0]]) - np.nan_to_num(rss[p[:, 1]])) ** 2, 0.0)
        stats = np.stack([both, one, sq], axis=1).astype(float)  # (pairs, 3, n_ap)
        for side in (0, 1):
            walks = data.rp_walk[p[:, side]]
            for w in np.unique(walks):
                per_walk[w] += stats[walks == w].sum(axis=0)
        for a in devs:
            for b in devs:
                m = (dev[p[:, 0]] == a) & (dev[p[:, 1]] == b)
                if m.any():
                    per_dev_pair[(a, b)] += stats[m].sum(axis=0)
    total = sum(per_dev_pair.values(), np.zeros((3, n_ap)))

    def map_sums(g: int) -> np.ndarray:
        rows, _ = case.groups[g]
        if case.protocol == "loo":
            return total - per_walk[data.rp_walk[rows[0]]]
        test_dev = dev[rows[0]]
        return sum((v for (a, b), v in per_dev_pair.items() if a != test_dev and b != test_dev), np.zeros((3, n_ap)))

    def weights(kind: str) -> Callable[[int], np.ndarray]:
        cache: dict[int, np.ndarray] = {}

        def f(g: int) -> np.ndarray:
            if g not in cache:
                n_both, n_one, sq = map_sums(g)
                k = STABILITY_PRIOR_PAIRS
                # Without any pair (a tiny map) every AP keeps weight 1.
                var0 = sq.sum() / n_both.sum() if n_both.sum() > 0 and sq.sum() > 0 else 1.0
                p0 = n_both.sum() / (n_both.sum() + n_one.sum()) if n_both.sum() > 0 else 1.0
                var = (sq + k * var0) / (n_both + k)
                p = (n_both + k * p0) / (n_both + n_one + k)
                w_var, w_det = var0 / var, p / p0
                cache[g] = {"var": w_var, "det": w_det, "both": w_var * w_det}[kind]
            return cache[g]

        return f

    return {"stab-var": weights("var"), "stab-det": weights("det"), "stab-both": weights("both")}


def densified_map(data: FloorData, fill_dbm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The RPs plus RPs interpolated every DENSIFY_SPACING_M between consecutive scans of a walk (no more
    than DENSIFY_MAX_GAP_S apart): RSS linear in dB above the fill value (an AP one end did not hear fades to
    the fill value), the position the walk survey gives at the interpolated time. Returns (rss, xy, walk,
    device) of all map rows, the original RPs first."""
    extra_rss, extra_t, extra_walk = [], [], []
    shifted = np.where(np.isnan(data.rss_dbm), 0.0, data.rss_dbm - fill_dbm)
    for w in range(len(data.walk_names)):
        rows = np.flatnonzero(data.rp_walk == w)
        rows = rows[np.argsort(data.rp_t_s[rows], kind="stable")]
        for a, b in zip(rows[:-1], rows[1:]):
            dt = data.rp_t_s[b] - data.rp_t_s[a]
            dist = float(np.hypot(*(data.rp_xy_m[b] - data.rp_xy_m[a])))
            n_new = int(math.ceil(dist / DENSIFY_SPACING_M)) - 1
            if dt <= 0 or dt > DENSIFY_MAX_GAP_S or n_new < 1:
                continue
            for j in range(1, n_new + 1):
                f = j / (n_new + 1)
                extra_rss.append((1 - f) * shifted[a] + f * shifted[b])
                extra_t.append(data.rp_t_s[a] + f * dt)
                extra_walk.append(w)
    if not extra_rss:
        return data.rss_dbm, data.rp_xy_m, data.rp_walk, data.rp_device
    ex = np.array(extra_rss)
    ex_rss = np.where(ex > 0, ex + fill_dbm, np.nan)
    ex_walk = np.array(extra_walk, dtype=np.int64)
    ex_t = np.array(extra_t)
    ex_xy = np.full((len(ex_t), 2), np.nan)
    for w in np.unique(ex_walk):
        m = ex_walk == w
        ex_xy[m] = data.label(int(w), ex_t[m])
    ok = np.isfinite(ex_xy).all(axis=1)
    rss = np.vstack([data.rss_dbm, ex_rss[ok]])
    xy = np.vstack([data.rp_xy_m, ex_xy[ok]])
    walk = np.concatenate([data.rp_walk, ex_walk[ok]])
    device = np.array([data.walk_device[w] for w in walk])
    return rss, xy, walk, device


def oracle_offsets_db(data: FloorData, case: Case, max_dist_m: float = 3.0) -> np.ndarray:
    """Per RP of the test walks, its walk's device offset against the fold's map as the truth tells it: the
    median over the walk of scan minus map RSS, on the APs both heard, each scan against the map RP nearest to
    its truth (within ``max_dist_m``). An upper bound for any online offset estimate; 0 where none is found."""
    out = np.zeros(data.rss_dbm.shape[0])
    for rows, allowed in case.groups:
        mrows = np.flatnonzero(allowed)
        tree = cKDTree(data.rp_xy_m[mrows])
        dist, near = tree.query(data.rp_xy_m[rows])
        for w in np.unique(data.rp_walk[rows]):
            sel = data.rp_walk[rows] == w
            ok = sel & (dist <= max_dist_m)
            if not ok.any():
                continue
            diff = data.rss_dbm[rows[ok]] - data.rss_dbm[mrows[near[ok]]]
            diff = diff[np.isfinite(diff)]
            if diff.size:
                out[rows[sel]] = float(np.median(diff))
    return out


def engine_wifi(data: FloorData, case: Case, config: Config, q_rss: Optional[np.ndarray] = None,
                map_rss: Optional[np.ndarray] = None, map_xy: Optional[np.ndarray] = None) -> np.ndarray:
    """The engine's single-scan ``wifi`` (``WifiLocator``, ``config``, no PDR links) on each group's test walks
    in time order, against a radio map of the group's map rows: (n, 3) of x, y and accepted (NaN where no
    position was computed). By default the scans and the map are the RPs themselves; ``q_rss`` replaces the
    scans' readings and ``map_rss``/``map_xy`` the map's rows (the case's groups then index those rows)."""
    q = data.rss_dbm if q_rss is None else q_rss
    m_rss = q if map_rss is None else map_rss
    m_xy = data.rp_xy_m if map_xy is None else map_xy
    out = np.full((q.shape[0], 3), np.nan)
    names = [f"ap{i}" for i in range(q.shape[1])]
    for rows, allowed in case.groups:
        mrows = np.flatnonzero(allowed)
        rmap = RadioMap.from_dense(m_xy[mrows], m_rss[mrows], ap_names=names, config=config)
        known = ~np.isnan(m_rss[mrows]).all(axis=0)
        for w in np.unique(data.rp_walk[rows]):
            wrows = rows[data.rp_walk[rows] == w]
            wrows = wrows[np.argsort(data.rp_t_s[wrows], kind="stable")]
            loc = WifiLocator(rmap, "wifi", config)
            for i in wrows:
                heard = np.flatnonzero(~np.isnan(q[i]))
                aps = [int(a) if known[a] else -1 for a in heard]
                f = loc.locate(float(data.rp_t_s[i]), aps, [float(v) for v in q[i, heard]])
                if f["x_m"] is not None:
                    out[i] = (f["x_m"], f["y_m"], float(bool(f["accepted"])))
    return out


def engine_track_errors(data: FloorData, rows: np.ndarray, fixes: np.ndarray) -> np.ndarray:
    """Errors at the scans ``rows`` of the engine's accepted fixes as the harness scores a trajectory: per
    walk, positions interpolated linearly in time between accepted fixes, the last one held, NaN before the
    first (``indoornav.evaluate.interpolate_positions``)."""
    from indoornav.evaluate import interpolate_positions

    err = np.full(rows.size, np.nan)
    for w in np.unique(data.rp_walk[rows]):
        sel = np.flatnonzero(data.rp_walk[rows] == w)
        r = rows[sel]
        order = np.argsort(data.rp_t_s[r], kind="stable")
        r, sel = r[order], sel[order]
        acc = fixes[sel, 2] == 1.0
        if not acc.any():
            continue
        x, y, inside = interpolate_positions(data.rp_t_s[r][acc], fixes[sel, 0][acc], fixes[sel, 1][acc],
                                             data.rp_t_s[r], hold_after=True)
        e = np.hypot(x - data.rp_xy_m[r, 0], y - data.rp_xy_m[r, 1])
        err[sel] = np.where(inside, e, np.nan)
    return err


# --------------------------------------------------------------------------------------------------------------
# One case: every factor.


def run_case(data: FloorData, protocol: str, stale_data: dict[float, FloorData], config: Config,
             log: Callable[[str], None]) -> dict[str, Any]:
    case = make_case(data, protocol)
    test = case.test_rows
    truth = data.rp_xy_m
    resid = np.array(data.labelling_residual_rms_m, dtype=float)
    res: dict[str, Any] = {"floor": data.floor.name, "protocol": protocol, "walks": len(data.walk_names),
                           "scans": int(test.size), "notes": list(data.notes),
                           "labelling_residual_rms_m": {"median": float(np.nanmedian(resid)) if resid.size else None,
                                                        "max": float(np.nanmax(resid)) if resid.size else None}}
    t0 = time.monotonic()

    def knn_errors(d2: np.ndarray, rp_xy: np.ndarray = truth, k: int = REF_K,
                   truth_xy: np.ndarray = truth) -> np.ndarray:
        nb = neighbours(d2, test)
        return errors_m(nb.position(rp_xy, k), truth_xy[test])

    # The RPs of the fold's map nearest to each truth: a scan farther than COVERED_M from all of them is in a
    # place the survey did not reach, where no fingerprint method can be right.
    nearest = np.full(test.size, np.nan)
    off = 0
    for rows, allowed in case.groups:
        nearest[off:off + rows.size] = cKDTree(truth[allowed]).query(truth[rows])[0]
        off += rows.size
    cov = nearest <= COVERED_M

    def S(e: np.ndarray, mask: Optional[np.ndarray] = None) -> dict[str, Any]:
        """Statistics of errors over the test scans (or the ``mask`` subset they were taken on), with those of
        the covered scans among them."""
        c = cov if mask is None else cov[mask]
        return {**summ(e, c.size), "covered": summ(e[c], int(c.sum()))}

    # Reference.
    d_ref = distances(data.rss_dbm, data.rss_dbm, case, euclid_penalty(REF_FILL_DBM))
    nb_ref = neighbours(d_ref, test)
    e_ref = errors_m(nb_ref.position(truth), truth[test])
    res["reference"] = S(e_ref)
    log(f"  reference {common.fmt(res['reference']['mean_m']).strip()} m ({time.monotonic() - t0:.0f} s)")

    bins = {}
    for lo, hi in zip(NEAREST_RP_BINS_M[:-1], NEAREST_RP_BINS_M[1:]):
        m = (nearest >= lo) & (nearest < hi)
        bins[f"{lo:g}-{hi:g}"] = {"share": float(m.mean()), **summ(e_ref[m])}
    res["nearest_rp"] = {"median_m": float(np.median(nearest)), "bins": bins,
                         "covered_share": float(np.mean(cov))}


    # Engine context.
    eng = engine_wifi(data, case, config)[test]
    acc = eng[:, 2] == 1.0
    e_eng = errors_m(eng[:, :2], truth[test])
    res["engine_wifi"] = {
        "accepted_share": float(acc.mean()) if acc.size else None,
        "accepted": S(e_eng[acc], acc),
        "all_positions": S(e_eng),
        "knn_on_accepted": S(e_ref[acc], acc),
        "knn_on_refused": S(e_ref[~acc], ~acc),
    }

    def engine_stats(fx: np.ndarray, track: np.ndarray, mask: Optional[np.ndarray] = None) -> dict[str, Any]:
        """The engine's fixes on the test scans (or the ``mask`` subset): accepted share, error of the accepted
        fixes, and error of the track the harness would score (accepted fixes interpolated in time)."""
        a = fx[:, 2] == 1.0
        e = errors_m(fx[:, :2], (truth[test] if mask is None else truth[test][mask]))
        m = np.ones(a.size, dtype=bool) if mask is None else mask
        return {"accepted_share": float(a.mean()) if a.size else None,
                "accepted": S(e[a], _expand(m, a)), "track": S(track, mask)}

    def _expand(mask: np.ndarray, inner: np.ndarray) -> np.ndarray:
        full = np.zeros(mask.size, dtype=bool)
        full[np.flatnonzero(mask)[inner]] = True
        return full

    engine_variants: dict[str, Any] = {}
    eng_all = engine_wifi(data, case, config)
    track_ref = engine_track_errors(data, test, eng_all[test])
    engine_variants["as is"] = engine_stats(eng_all[test], track_ref)
    k2 = Config.from_toml("[wifi]\nk_nearest = 2\n", "k = 2")
    eng_k2 = engine_wifi(data, case, k2)
    engine_variants["k = 2"] = engine_stats(eng_k2[test], engine_track_errors(data, test, eng_k2[test]))
    res["engine_variants"] = engine_variants

    # k.
    res["k"] = {str(k): S(errors_m(nb_ref.position(truth, k), truth[test])) for k in range(1, K_MAX + 1)}

    # Lag: a constant shift of the truth, and of map and truth together.
    shift_xy = {dt: data.labels_at(data.rp_t_s - dt) for dt in SHIFTS_S}
    common_ok = np.all([np.isfinite(shift_xy[dt][test]).all(axis=1) for dt in SHIFTS_S], axis=0)
    shifts = {}
    for dt in SHIFTS_S:
        sxy = shift_xy[dt]
        map_xy = np.where(np.isfinite(sxy), sxy, truth)  # an RP the shift takes off its walk keeps its place
        shifts[f"{dt:g}"] = {
            "truth_only": S(errors_m(nb_ref.position(truth), sxy[test])[common_ok], common_ok),
            "map_and_truth": S(errors_m(nb_ref.position(map_xy), sxy[test])[common_ok], common_ok),
        }
    res["shift"] = {"scans": int(common_ok.sum()), "by_shift_s": shifts}
    # Lag from the readings' own last-seen times (Microsoft).
    if np.isfinite(data.seen_median_t_s).any():
        age = data.rp_t_s - data.seen_median_t_s
        speed = []
        for w in range(len(data.walk_names)):
            rows = np.flatnonzero(data.rp_walk == w)
            rows = rows[np.argsort(data.rp_t_s[rows])]
            if rows.size > 1:
                step = np.hypot(*np.diff(truth[rows], axis=0).T) / np.maximum(np.diff(data.rp_t_s[rows]), 1e-3)
                speed.append(step)
        lag = {"median_age_s": float(np.nanmedian(age[test])),
               "median_speed_mps": float(np.median(np.concatenate(speed))) if speed else None}
        for key, tt in (("median", data.seen_median_t_s), ("mean", data.seen_mean_t_s)):
            xy_seen = data.labels_at(np.where(np.isfinite(tt), tt, data.rp_t_s))
            ok = np.isfinite(xy_seen[test]).all(axis=1) & np.isfinite(tt[test])
            map_xy = np.where(np.isfinite(xy_seen), xy_seen, truth)
            lag[key] = {
                "scans": int(ok.sum()),
                "at_delivery": S(e_ref[ok], ok),
                "truth_at_seen": S(errors_m(nb_ref.position(truth), xy_seen[test])[ok], ok),
                "map_and_truth_at_seen": S(errors_m(nb_ref.position(map_xy), xy_seen[test])[ok], ok),
            }
        res["lag"] = lag
        # The reader's stale cut: other maps, compared on the scans all variants have.
        keys = {}
        for thr, sd in stale_data.items():
            keys[thr] = {(sd.walk_names[w], round(float(t), 6)): i
                         for i, (w, t) in enumerate(zip(sd.rp_walk, sd.rp_t_s))}
        ref_keys = [(data.walk_names[w], round(float(t), 6)) for w, t in zip(data.rp_walk[test], data.rp_t_s[test])]
        both = np.array([all(k in keys[thr] for thr in stale_data) for k in ref_keys], dtype=bool)
        stale = {"scans": int(both.sum())}
        for thr, sd in stale_data.items():
            sc = make_case(sd, protocol)
            d_s = distances(sd.rss_dbm, sd.rss_dbm, sc, euclid_penalty(REF_FILL_DBM))
            nb_s = neighbours(d_s, sc.test_rows)
            pos_s = np.full((sd.rss_dbm.shape[0], 2), np.nan)
            pos_s[sc.test_rows] = nb_s.position(sd.rp_xy_m)
            idx = np.array([keys[thr][k] for k, b in zip(ref_keys, both) if b], dtype=np.int64)
            e = errors_m(pos_s[idx], sd.rp_xy_m[idx])
            heard = (~np.isnan(sd.rss_dbm[idx])).sum(axis=1)
            stale[f"{thr:g}"] = {**S(e, both), "aps_per_scan": float(np.mean(heard)),
                                 "median_age_s": float(np.nanmedian((sd.rp_t_s - sd.seen_median_t_s)[idx]))}
            # The engine on the same reading: it already averages two scans, which unions their APs.
            fx = engine_wifi(sd, sc, config)
            tr = np.full(sd.rss_dbm.shape[0], np.nan)
            tr[sc.test_rows] = engine_track_errors(sd, sc.test_rows, fx[sc.test_rows])
            engine_variants[f"stale cut {thr:g} s"] = engine_stats(fx[idx], tr[idx], both)
        res["stale"] = stale
    log(f"  lag done ({time.monotonic() - t0:.0f} s)")

    # Virtual APs (meaningless on anonymised MACs, where one prefix holds most BSSIDs).
    gid, counts = virtual_ap_groups(data.ap_bssid, data.ap_freq_mhz)
    prefixes: dict[str, int] = {}
    for b in data.ap_bssid:
        prefixes[b[:14]] = prefixes.get(b[:14], 0) + 1
    anonymised = max(prefixes.values()) > 0.3 * len(data.ap_bssid)
    vap: dict[str, Any] = {"bssids": len(data.ap_bssid), "groups": int(gid.max()) + 1, "joined_by_rule": counts,
                           "anonymised": anonymised}
    if not anonymised:
        sizes = np.bincount(gid)
        vap["bssids_in_multi_groups"] = int(sizes[sizes > 1].sum())
        vap["median_pair_rss_diff_db"] = group_rss_spread_db(data.rss_dbm, gid)
        # How many of a group's members a scan reports when it reports the group at all.
        heard = ~np.isnan(data.rss_dbm)
        shares = []
        for g in np.flatnonzero(sizes > 1):
            h = heard[:, gid == g]
            h = h[h.any(axis=1)]
            if h.size:
                shares.append(h.mean())
        vap["members_heard_share"] = float(np.mean(shares)) if shares else None
        for how in ("max", "mean"):
            m = merge_columns(data.rss_dbm, gid, how)
            vap[how] = S(knn_errors(distances(m, m, case, euclid_penalty(REF_FILL_DBM))))
            if how == "max":
                fx = engine_wifi(data, case, config, q_rss=m)
                engine_variants["virtual APs merged (max)"] = engine_stats(
                    fx[test], engine_track_errors(data, test, fx[test]))
        # Only members that read alike in the survey (the whole floor's readings; no positions used).
        vgid, vstats = validated_groups(data.rss_dbm, gid)
        vap["validated"] = vstats
        m = merge_columns(data.rss_dbm, vgid, "max")
        vap["validated_max"] = S(knn_errors(distances(m, m, case, euclid_penalty(REF_FILL_DBM))))
    res["virtual_aps"] = vap

    # Device offset, as the truth tells it (an upper bound for the engine's online estimate).
    offs = oracle_offsets_db(data, case)
    q_off = data.rss_dbm - offs[:, None]
    res["device_offset"] = {
        "per_walk_offset_db": {data.walk_names[w]: float(offs[data.rp_walk == w][0])
                               for w in np.unique(data.rp_walk[test])},
        "removed": S(knn_errors(distances(q_off, data.rss_dbm, case, euclid_penalty(REF_FILL_DBM)))),
    }

    # Bands.
    is5 = data.ap_freq_mhz >= BAND_5GHZ_MIN_MHZ
    bands = {"aps_2g4": int((~is5).sum()), "aps_5g": int(is5.sum())}
    for label, cols in (("2g4_only", ~is5), ("5g_only", is5)):
        if cols.any():
            sub = data.rss_dbm[:, cols]
            bands[label] = S(knn_errors(distances(sub, sub, case, euclid_penalty(REF_FILL_DBM))))
    res["bands"] = bands

    # RSS levels.
    weakest = {}
    for dev in sorted(set(data.walk_device)):
        rows = np.flatnonzero(data.rp_device == dev)
        per_scan_min = np.nanmin(data.rss_dbm[rows], axis=1)
        vals = data.rss_dbm[rows][~np.isnan(data.rss_dbm[rows])]
        weakest[dev] = {"scan_min_p5_p50_p95_dbm": [float(v) for v in np.percentile(per_scan_min, [5, 50, 95])],
                        "readings_p1_dbm": float(np.percentile(vals, 1)), "min_dbm": float(vals.min())}
    levels: dict[str, Any] = {"weakest_per_device": weakest}
    for thr in THRESHOLDS_DBM:
        cut = np.where(data.rss_dbm >= thr, data.rss_dbm, np.nan)
        for label, fill in (("fill_5db_below", thr - 5.0), ("fill_100", REF_FILL_DBM)):
            if fill > thr:
                continue
            levels[f"{thr:g} {label}"] = S(knn_errors(distances(cut, cut, case, euclid_penalty(fill))))
    res["levels"] = levels
    log(f"  levels done ({time.monotonic() - t0:.0f} s)")

    # Distances: AP stability weights and the probabilistic distance.
    metrics: dict[str, Any] = {}
    stab = stability_weights(data, case, data.rss_dbm)
    for name, wfun in stab.items():
        metrics[name] = S(knn_errors(distances(data.rss_dbm, data.rss_dbm, case, euclid_penalty(REF_FILL_DBM),
                                               wfun)))
    detect = float(np.nanpercentile(data.rss_dbm, PROB_DETECTION_PERCENTILE))
    metrics["detection_level_dbm"] = detect
    for sigma in (4.0, PROB_SIGMA_DB, 8.0):
        for min_p in (0.001, PROB_MIN_MISS_P, 0.05):
            if sigma != PROB_SIGMA_DB and min_p != PROB_MIN_MISS_P:
                continue  # one parameter away from the defaults at a time
            d_p = distances(data.rss_dbm, data.rss_dbm, case, prob_penalty(detect, sigma, min_p))
            metrics[f"prob sigma={sigma:g} p={min_p:g}"] = S(knn_errors(d_p))
    wstab = stab["stab-both"]
    metrics["prob+stab-both"] = S(knn_errors(distances(data.rss_dbm, data.rss_dbm, case,
                                                       prob_penalty(detect), wstab)))
    res["metrics"] = metrics
    log(f"  metrics done ({time.monotonic() - t0:.0f} s)")

    # Densified map.
    rss_m, xy_m, walk_m, dev_m = densified_map(data, REF_FILL_DBM)
    dcase = make_case(data, protocol, walk_m, dev_m)
    d_dense = distances(data.rss_dbm, rss_m, dcase, euclid_penalty(REF_FILL_DBM))
    res["densified"] = {"map_rows": int(rss_m.shape[0]), "original_rows": int(data.rss_dbm.shape[0]),
                        **S(errors_m(neighbours(d_dense, test).position(xy_m), truth[test]))}
    fx = engine_wifi(data, dcase, config, map_rss=rss_m, map_xy=xy_m)
    engine_variants["densified map"] = engine_stats(fx[test], engine_track_errors(data, test, fx[test]))
    log(f"  densified done ({time.monotonic() - t0:.0f} s)")
    res["elapsed_s"] = time.monotonic() - t0
    return res


# --------------------------------------------------------------------------------------------------------------
# Tables.


def _m(d: Optional[dict], key: str = "mean_m", subset: str = "all") -> Optional[float]:
    if d is None:
        return None
    return d.get(key) if subset == "all" else (d.get("covered") or {}).get(key)


def _c(d: Optional[dict]) -> str:
    """A cell "mean over all scans / mean over the covered ones"."""
    if d is None:
        return "-"
    return f"{common.fmt(_m(d)).strip()} / {common.fmt(_m(d, subset='covered')).strip()}"


def _name(r: dict[str, Any]) -> str:
    return f"{r['floor']} {r['protocol']}"


def _shift_words(dt_s: float) -> str:
    """A shift of SHIFTS_S in words (positive: earlier than the delivery time)."""
    if dt_s == 0:
        return "none"
    return f"{abs(dt_s):g} s {'earlier' if dt_s > 0 else 'later'}"


def tables(results: list[dict[str, Any]]) -> str:
    f = common.fmt
    out = []

    rows = []
    for r in results:
        e = r["engine_wifi"]
        lr = r["labelling_residual_rms_m"]
        rows.append([_name(r), str(r["walks"]), str(r["scans"]), f"{f(lr['median'], 3, 1)} / {f(lr['max'], 3, 1)}",
                     f(r["nearest_rp"]["median_m"], 4, 1),
                     f(100 * r["nearest_rp"]["covered_share"], 3, 0), _c(r["reference"]),
                     f(_m(r["reference"], "p75_m")),
                     f(None if e["accepted_share"] is None else 100 * e["accepted_share"], 3, 0), _c(e["accepted"]),
                     _c(e["knn_on_accepted"]), _c(e["knn_on_refused"])])
    out.append("### Reference (plain kNN) and the engine's single scan; cells: all scans / covered scans\n\n" +
               common.markdown_table(
                   ["case", "walks", "scans", "labelling residual median / max m", "nearest RP median m",
                    "covered %", "kNN mean", "kNN p75",
                    "engine acc %", "engine mean (acc)", "kNN on engine-acc", "kNN on engine-refused"], rows))

    rows = []
    for r in results:
        b = r["nearest_rp"]["bins"]
        rows.append([_name(r)] + [f"{100 * v['share']:.0f} % / {f(v['mean_m']).strip()}" for v in b.values()])
    out.append("### Error by distance from the truth to the nearest RP of the fold's map (share of scans / mean "
               "m)\n\n" + common.markdown_table(["case"] + [f"{k} m" for k in results[0]["nearest_rp"]["bins"]],
                                                  rows))

    rows = []
    for r in results:
        s = r["shift"]["by_shift_s"]
        best = min(s, key=lambda k: s[k]["map_and_truth"]["covered"]["mean_m"] or math.inf)
        row = [_name(r), _c(s["0"]["truth_only"]), _c(s["1"]["truth_only"]), _c(s["1"]["map_and_truth"]),
               _c(s["2"]["map_and_truth"]), _c(s["-1"]["map_and_truth"]),
               f"{_shift_words(float(best))}: {f(_m(s[best]['map_and_truth'], subset='covered')).strip()}"]
        lag = r.get("lag")
        if lag:
            row += [f(lag["median_age_s"]), f(lag["median_speed_mps"]), _c(lag["median"]["at_delivery"]),
                    _c(lag["median"]["truth_at_seen"]), _c(lag["median"]["map_and_truth_at_seen"]),
                    _c(lag["mean"]["map_and_truth_at_seen"])]
        else:
            row += ["-"] * 6
        rows.append(row)
    out.append("### Lag: truth (and map) taken at another time than the delivery time; all / covered\n\n" +
               common.markdown_table(
                   ["case", "as is", "truth 1 s earlier", "both 1 s earlier", "both 2 s earlier", "both 1 s later",
                    "best shift (covered mean)",
                    "median age s", "speed m/s", "at delivery", "truth at median seen", "both at median seen",
                    "both at mean seen"], rows))

    rows = []
    for r in results:
        st = r.get("stale")
        if not st:
            continue
        rows.append([_name(r), str(st["scans"])] + [
            f"{_c(st[k])} ({st[k]['aps_per_scan']:.0f} APs, {st[k]['median_age_s']:.1f} s)"
            for k in ("1.5", "2.5", "5", "600")])
    if rows:
        out.append("### The reader's stale cut (Microsoft): mean all / covered (APs per scan, median age)\n\n" +
                   common.markdown_table(["case", "scans", "1.5 s", "2.5 s (default)", "5 s", "600 s (all)"], rows))

    rows = []
    for r in results:
        v = r["virtual_aps"]
        if v["anonymised"]:
            rows.append([_name(r), str(v["bssids"]), "-", "-", "-", "-", "-", "-", _c(r["reference"]),
                         "anonymised MACs", "-", "-"])
            continue
        j = v["joined_by_rule"]
        va = v["validated"]
        rows.append([_name(r), str(v["bssids"]), str(v["groups"]), str(v["bssids_in_multi_groups"]),
                     f"{j['first5']}/{j['last5']}/{j['nibble']}", f(v["median_pair_rss_diff_db"], 4, 1),
                     f(None if v.get("members_heard_share") is None else 100 * v["members_heard_share"], 3, 0),
                     f"{va['pairs_read_alike']}/{va['pairs_co_heard']} ({va['groups']})",
                     _c(r["reference"]), _c(v["max"]), _c(v["mean"]), _c(v["validated_max"])])
    out.append("### Virtual APs merged (one radio, several BSSIDs); all / covered\n\n" + common.markdown_table(
        ["case", "BSSIDs", "groups", "in groups >1", "joined first5/last5/nibble", "dRSS to first member dB",
         "members heard %", "pairs alike / co-heard (groups)", "as is", "merged max", "merged mean", "alike only, max"], rows))

    rows = []
    for r in results:
        o = np.array(list(r["device_offset"]["per_walk_offset_db"].values()))
        rows.append([_name(r), f"{np.median(o):.1f} ({o.min():.1f} to {o.max():.1f})", _c(r["reference"]),
                     _c(r["device_offset"]["removed"])])
    out.append("### Device offset per test walk against its fold's map (truth-matched, dB: median, range) and "
               "plain kNN with it removed; all / covered\n\n" + common.markdown_table(
                   ["case", "offset dB", "as is", "offset removed"], rows))

    rows = []
    for r in results:
        b = r["bands"]
        cell = lambda d: "-" if d is None or d["fix_share"] is None else (  # noqa: E731
            f"{_c(d)} ({100 * d['fix_share']:.0f} %)")
        rows.append([_name(r), f"{b['aps_2g4']}/{b['aps_5g']}", cell(b.get("2g4_only")), cell(b.get("5g_only")),
                     _c(r["reference"])])
    out.append("### Bands: mean all / covered (share of scans with a fix)\n\n" + common.markdown_table(
        ["case", "APs 2.4/5", "2.4 GHz only", "5 GHz only", "both"], rows))

    rows = []
    for r in results:
        lv = r["levels"]
        weak = "; ".join(f"{d.split()[-1]} {v['scan_min_p5_p50_p95_dbm'][1]:.0f} (p1 {v['readings_p1_dbm']:.0f}, "
                         f"min {v['min_dbm']:.0f})" for d, v in lv["weakest_per_device"].items())
        row = [_name(r), weak]
        row += [_c(lv.get(f"{t:g} fill_5db_below")) for t in THRESHOLDS_DBM]
        row += [_c(lv.get(f"{t:g} fill_100")) for t in THRESHOLDS_DBM[:-1]]
        rows.append(row)
    out.append("### RSS levels: weakest reading per scan (median; p1 and min of the readings, dBm) and mean error "
               "by threshold / missing value; all / covered\n\n" +
               common.markdown_table(["case", "weakest per scan"] + [f"{t:g}/{t - 5:g}" for t in THRESHOLDS_DBM] +
                                     [f"{t:g}/-100" for t in THRESHOLDS_DBM[:-1]], rows))

    cols = ["as is", "k = 2", "stale cut 2.5 s", "stale cut 5 s", "stale cut 600 s", "virtual APs merged (max)",
            "densified map"]
    rows = []
    for r in results:
        ev = r["engine_variants"]
        cell = lambda d: "-" if d is None or d["accepted_share"] is None else (  # noqa: E731
            f"{100 * d['accepted_share']:.0f} %: {_c(d['track'])}")
        rows.append([_name(r)] + [cell(ev.get(c)) for c in cols])
    out.append("### The engine's single scan with the factor (accepted share: mean error of the track scored "
               "like the harness, all / covered; the stale columns on the scans all readings share)\n\n" +
               common.markdown_table(["case"] + cols, rows))

    rows = [[_name(r)] + [_c(r["k"][str(k)]) for k in range(1, K_MAX + 1)] for r in results]
    out.append("### k (plain kNN, mean all / covered)\n\n" + common.markdown_table(
        ["case"] + [f"k={k}" for k in range(1, K_MAX + 1)], rows))

    rows = []
    for r in results:
        mt = r["metrics"]
        prob_keys = [k for k in mt if k.startswith("prob sigma")]
        pv = [v for v in (_m(mt[k], subset="covered") for k in prob_keys) if v is not None]
        rows.append([_name(r), _c(r["reference"]), _c(mt["stab-var"]), _c(mt["stab-det"]), _c(mt["stab-both"]),
                     _c(mt[f"prob sigma={PROB_SIGMA_DB:g} p={PROB_MIN_MISS_P:g}"]), _c(mt["prob+stab-both"]),
                     f"{min(pv):.2f}-{max(pv):.2f}" if pv else "-", f(mt["detection_level_dbm"], 4, 0),
                     _c(r["densified"]),
                     f"{r['densified']['map_rows']}/{r['densified']['original_rows']}"])
    out.append("### Distance prototypes and the densified map (mean all / covered)\n\n" + common.markdown_table(
        ["case", "Euclid", "stab-var", "stab-det", "stab-both", "prob", "prob+stab", "prob covered, sigma 4-8 / p",
         "detect dBm", "densified", "map rows"], rows))
    return "\n\n".join(out)


def factor_variants(r: dict[str, Any]) -> dict[str, tuple[Optional[dict], Optional[dict]]]:
    """Per factor, (as is, with the factor controlled) on the same scans."""
    ref = r["reference"]
    v: dict[str, tuple[Optional[dict], Optional[dict]]] = {}
    lag = r.get("lag")
    if lag:
        v["lag: map and truth at the readings' median last-seen time"] = (
            lag["median"]["at_delivery"], lag["median"]["map_and_truth_at_seen"])
        st = r["stale"]
        v["stale cut 2.5 s -> keep every cached entry"] = (st["2.5"], st["600"])
        v["stale cut 2.5 s -> 5 s"] = (st["2.5"], st["5"])
    s = r["shift"]["by_shift_s"]
    v["lag: map and truth 1 s earlier"] = (s["0"]["map_and_truth"], s["1"]["map_and_truth"])
    v["lag: map and truth 1 s later"] = (s["0"]["map_and_truth"], s["-1"]["map_and_truth"])
    vap = r["virtual_aps"]
    if not vap["anonymised"]:
        v["virtual APs merged (max)"] = (ref, vap["max"])
        v["virtual APs merged (mean)"] = (ref, vap["mean"])
        v["virtual APs merged where they read alike (max)"] = (ref, vap["validated_max"])
    v["device offset removed (oracle per walk)"] = (ref, r["device_offset"]["removed"])
    v["5 GHz only"] = (ref, r["bands"].get("5g_only"))
    v["2.4 GHz only"] = (ref, r["bands"].get("2g4_only"))
    for t in THRESHOLDS_DBM[:-1]:
        v[f"threshold {t:g}, missing {t - 5:g}"] = (ref, r["levels"].get(f"{t:g} fill_5db_below"))
    for k in (1, 2, 3, 6, 8):
        v[f"k = {k}"] = (ref, r["k"][str(k)])
    mt = r["metrics"]
    v["AP weights: RSS repeatability"] = (ref, mt["stab-var"])
    v["AP weights: detection repeatability"] = (ref, mt["stab-det"])
    v["AP weights: both"] = (ref, mt["stab-both"])
    v["probabilistic distance"] = (ref, mt[f"prob sigma={PROB_SIGMA_DB:g} p={PROB_MIN_MISS_P:g}"])
    v["probabilistic distance + AP weights"] = (ref, mt["prob+stab-both"])
    v["densified map"] = (ref, r["densified"])
    return v


def ranking(results: list[dict[str, Any]]) -> tuple[str, dict[str, Any]]:
    """Mean error removed by each factor (as is minus controlled; positive helps), per case and averaged over
    the floors' leave-one-out cases, on all scans and on the covered ones."""
    per_case = {_name(r): factor_variants(r) for r in results}
    names: list[str] = []
    for v in per_case.values():
        names += [n for n in v if n not in names]
    summary: dict[str, Any] = {}
    text = []
    for subset in ("all", "covered"):
        rows = []
        for n in names:
            gains, xgains = [], []
            for r in results:
                pair = per_case[_name(r)].get(n)
                if pair is None or pair[1] is None:
                    continue
                a, b = _m(pair[0], subset=subset), _m(pair[1], subset=subset)
                if a is None or b is None:
                    continue
                (gains if r["protocol"] == "loo" else xgains).append(a - b)
            entry = {"mean_gain_m": float(np.mean(gains)) if gains else None,
                     "floors_helped": int(sum(g > 0 for g in gains)), "floors": len(gains),
                     "worst_gain_m": float(min(gains)) if gains else None,
                     "cross_device_mean_gain_m": float(np.mean(xgains)) if xgains else None}
            summary.setdefault(n, {})[subset] = entry
            rows.append([n, common.fmt(entry["mean_gain_m"]), f"{entry['floors_helped']}/{entry['floors']}",
                         common.fmt(entry["worst_gain_m"]), common.fmt(entry["cross_device_mean_gain_m"])])
        rows.sort(key=lambda row: -float(row[1]) if row[1].strip() != "-" else math.inf)
        what = "every scan" if subset == "all" else f"covered scans (an RP within {COVERED_M:g} m)"
        text.append(f"### Ranking on {what}: mean error removed (m), averaged over the floors (leave one walk out)"
                    "\n\n" + common.markdown_table(
                        ["factor", "mean gain m", "floors helped", "worst floor m", "cross-device gain m"], rows))
    # The engine with the factor: the harness-like track error against the engine as it is (same scans).
    rows = []
    for n, base in (("k = 2", "as is"), ("stale cut 5 s", "stale cut 2.5 s"), ("stale cut 600 s", "stale cut 2.5 s"),
                    ("virtual APs merged (max)", "as is"), ("densified map", "as is")):
        for subset in ("all", "covered"):
            gains, xgains = [], []
            for r in results:
                ev = r["engine_variants"]
                if n not in ev or base not in ev:
                    continue
                a, b = _m(ev[base]["track"], subset=subset), _m(ev[n]["track"], subset=subset)
                if a is None or b is None:
                    continue
                (gains if r["protocol"] == "loo" else xgains).append(a - b)
            entry = {"mean_gain_m": float(np.mean(gains)) if gains else None,
                     "floors_helped": int(sum(g > 0 for g in gains)), "floors": len(gains),
                     "worst_gain_m": float(min(gains)) if gains else None,
                     "cross_device_mean_gain_m": float(np.mean(xgains)) if xgains else None}
            summary.setdefault(f"engine: {n}", {})[subset] = entry
            rows.append([f"engine: {n}", subset, common.fmt(entry["mean_gain_m"]),
                         f"{entry['floors_helped']}/{entry['floors']}", common.fmt(entry["worst_gain_m"]),
                         common.fmt(entry["cross_device_mean_gain_m"])])
    text.append("### The engine's single scan with the factor: track error removed (m), averaged over the floors "
                "(leave one walk out)\n\n" + common.markdown_table(
                    ["factor", "scans", "mean gain m", "floors helped", "worst floor m", "cross-device gain m"], rows))
    for n in names:
        summary[n]["per_case"] = {
            c: [None if p is None else _m(p, subset=s) for p in v.get(n, (None, None)) for s in ("all", "covered")]
            for c, v in per_case.items()}
    return "\n\n".join(text), summary


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=common.default_data_root(), help="the shared data folder")
    ap.add_argument("--floors", help="comma-separated floor names (default: all)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(common.QUICK_FLOORS_FAST)}")
    ap.add_argument("--protocols", default="loo,cross-device")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--out", type=Path, help="write the markdown tables here")
    ap.add_argument("--tables-from", type=Path, help="only print the tables of an earlier --json result")
    args = ap.parse_args(argv)
    if args.tables_from:
        cases = json.loads(args.tables_from.read_text(encoding="utf-8"))["cases"]
        print(tables(cases) + "\n\n" + ranking(cases)[0])
        return 0
    floors = common.select_floors(args.floors or (",".join(common.QUICK_FLOORS_FAST) if args.quick else None))
    wanted = {p.strip() for p in args.protocols.split(",") if p.strip()}
    config = Config.default()
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    results = []
    checks = {}
    for floor in floors:
        ds = common.load_dataset(floor, args.data)
        if ds is None:
            continue
        t0 = time.monotonic()
        try:
            data = load_floor(floor, ds, config)
        except Exception as e:  # one floor that cannot be surveyed must not hide the others
            log(f"{floor.name}: cannot survey: {type(e).__name__}: {e}")
            continue
        checks[floor.name] = check_walks_independent(data)
        log(f"{floor.name}: {len(data.walk_names)} walks, {data.rss_dbm.shape[0]} RPs, {data.rss_dbm.shape[1]} APs, "
            f"fold maps are subsets of the full map: {checks[floor.name]} ({time.monotonic() - t0:.0f} s)")
        stale_data: dict[float, FloorData] = {}
        if np.isfinite(data.seen_median_t_s).any():
            for thr in STALE_THRESHOLDS_S:
                cfg = Config.from_toml(f"[reader]\nwifi_stale_threshold_s = {thr!r}\n", "stale cut")
                recs = [nio.read(r.path, config=cfg) for r in data.recordings]
                stale_data[thr] = load_floor(floor, ds, cfg, recordings=recs, steps=data.steps)
        for protocol in floor.protocols:
            if protocol not in wanted:
                continue
            log(f"{floor.name} {protocol}")
            try:
                results.append(run_case(data, protocol, stale_data, config, log))
            except Exception as e:
                log(f"{floor.name} {protocol}: failed: {type(e).__name__}: {e}")
    if not results:
        log("nothing to report")
        return 1
    text = tables(results)
    rank_text, rank = ranking(results)
    text = text + "\n\n" + rank_text
    print(text)
    if args.out:
        args.out.write_text(text + "\n", encoding="utf-8")
    if args.json:
        args.json.write_text(json.dumps({"cases": results, "ranking": rank, "fold_map_is_subset": checks,
                                         "parameters": {"k": REF_K, "fill_dbm": REF_FILL_DBM,
                                                        "prob_sigma_db": PROB_SIGMA_DB,
                                                        "prob_min_miss_p": PROB_MIN_MISS_P,
                                                        "pair_radius_m": PAIR_RADIUS_M}},
                                        indent=1, default=float), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
