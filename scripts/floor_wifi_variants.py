#!/usr/bin/env python3
"""Other ways to tell the floor from one WiFi scan, measured against the engine's rule on the shared buildings.

Leave one walk out inside each building map of ``floors_from_wifi.py`` (cached in ``--cache``): every scan
(survey RP) of a walk against the RPs of the other walks, in numpy. Printed per building: the share of single
scans on the right floor, per floor and overall, and the share of walks whose majority of scans is right.

- ``best-rp``: the engine's rule (``floor::wifi``), the floor of the best RP by RMS distance over the APs either
  side heard (missing at -100 dBm);
- ``strong-T``: the same RMS over only the APs heard above T dBm on either side (weak readings through a ceiling
  say little about the floor);
- ``ap-floor``: each AP gets the floor where the training walks heard it strongest (mean of its three strongest
  readings); a scan votes for floors with weight (RSS + 100)^2 per AP;
- ``best-rp+ap-floor``: the product of ``best-rp``'s Gaussian score (width ``--sigma-db``) and ``ap-floor``'s
  vote share, each floored at 0.05;
- ``naive-bayes``: a radio model of each floor as a whole, blind to where on the floor a scan was taken: per
  AP, the share of the floor's training scans that heard it (add-half smoothed) and a normal law of its RSS
  when heard (the variance shrunk towards 6 dB with the weight of 3 readings); a scan's log-likelihood sums,
  over the APs it heard, the detection and the RSS terms and, over the APs it did not hear, the miss terms.
  It needs no RP near the walker, which is what fails on site2's thinly surveyed top floor;
- ``best-rp+naive-bayes``: the product of ``best-rp``'s Gaussian score and ``naive-bayes``'s posterior, each
  floored at 0.05.

    python scripts/floor_wifi_variants.py [--buildings site1,site2,ipin] [--sigma-db 2] [--cache out/floors]

site2 takes about 2 minutes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floors_from_wifi import add_building_options, building_maps  # noqa: E402

MISSING_DBM = -100.0
STRONG_DBM = (-80.0, -75.0, -70.0)


def dense(site) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = site.wifi
    x = np.full((len(w["walk"]), len(site.aps["bssid"])), MISSING_DBM)
    x[w["row_rp"], w["row_ap"]] = np.maximum(w["row_rss_dbm"], MISSING_DBM)
    return x, np.asarray(w["walk"]), np.asarray(w["floor"])


def best_per_floor(d: np.ndarray, rp_floor: np.ndarray, floors: np.ndarray) -> np.ndarray:
    return np.array([d[rp_floor == f].min() if (rp_floor == f).any() else np.inf for f in floors])


def naive_bayes_model(
    xt: np.ndarray, ht: np.ndarray, ft: np.ndarray, floors: np.ndarray, sigma0_db: float = 6.0, prior_n: float = 3.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per floor and AP: detection probability, mean RSS when heard, its standard deviation (dB)."""
    p = np.zeros((len(floors), xt.shape[1]))
    mu = np.full_like(p, -95.0)
    sd = np.full_like(p, sigma0_db)
    for i, f in enumerate(floors):
        on = ft == f
        h = ht[on]
        c = h.sum(0)
        p[i] = (c + 0.5) / (on.sum() + 1.0)
        mu[i] = np.where(c > 0, np.where(h, xt[on], 0.0).sum(0) / np.maximum(c, 1), -95.0)
        ss = np.where(h, (xt[on] - mu[i]) ** 2, 0.0).sum(0)
        sd[i] = np.sqrt((ss + prior_n * sigma0_db**2) / (c + prior_n))
    return p, mu, sd


def naive_bayes_log_likelihood(q: np.ndarray, heard_q: np.ndarray, known: np.ndarray, model) -> np.ndarray:
    p, mu, sd = model
    h, miss = heard_q, ~heard_q & known
    rss = -0.5 * ((q[h] - mu[:, h]) / sd[:, h]) ** 2 - np.log(sd[:, h])
    return (np.log(p[:, h]) + rss).sum(1) + np.log1p(-p[:, miss]).sum(1)


def run(name: str, site, sigma_db: float) -> None:
    x, walk, floor = dense(site)
    floors = np.unique(floor)
    heard = x > MISSING_DBM
    methods = ["best-rp"] + [f"strong{t:.0f}" for t in STRONG_DBM] + ["ap-floor", "best-rp+ap-floor"]
    methods += ["naive-bayes", "best-rp+naive-bayes"]
    hits = {m: [] for m in methods}
    walk_hits = {m: [] for m in methods}
    for wk in np.unique(walk):
        te, tr = walk == wk, walk != wk
        xt, ft, ht = x[tr], floor[tr], heard[tr]
        top3 = np.full((len(floors), x.shape[1]), MISSING_DBM)
        for i, f in enumerate(floors):
            on = np.where(ht[ft == f], xt[ft == f], MISSING_DBM)
            if len(on):
                top3[i] = -np.sort(-on, axis=0)[:3].mean(axis=0)
        ap_floor = floors[top3.argmax(axis=0)]
        nb = naive_bayes_model(xt, ht, ft, floors)
        known = ht.any(0)
        truth = np.bincount(floor[te] - floors.min()).argmax() + floors.min()
        votes = {m: np.zeros(len(floors)) for m in methods}
        for q in np.where(te)[0]:
            sq = (xt - x[q]) ** 2
            score = {}
            both = ht | heard[q]
            rms = np.sqrt((sq * both).sum(1) / np.maximum(both.sum(1), 1))
            score["best-rp"] = best_per_floor(rms, ft, floors)
            for t in STRONG_DBM:
                strong = (xt > t) | (x[q] > t)
                d = np.sqrt((sq * strong).sum(1) / np.maximum(strong.sum(1), 1))
                d[strong.sum(1) == 0] = np.inf
                score[f"strong{t:.0f}"] = best_per_floor(d, ft, floors)
            h = heard[q]
            weight = (x[q][h] - MISSING_DBM) ** 2
            vote = np.array([weight[ap_floor[h] == f].sum() for f in floors])
            score["ap-floor"] = -vote
            b = score["best-rp"]
            gauss = np.maximum(np.exp(-0.5 * ((b - b.min()) / sigma_db) ** 2), 0.05)
            share = np.maximum(vote / max(vote.sum(), 1e-9), 0.05)
            score["best-rp+ap-floor"] = -(np.log(gauss) + np.log(share))
            ll = naive_bayes_log_likelihood(x[q], h, known, nb)
            score["naive-bayes"] = -ll
            post = np.exp(ll - ll.max())
            post = np.maximum(post / post.sum(), 0.05)
            score["best-rp+naive-bayes"] = -(np.log(gauss) + np.log(post))
            for m in methods:
                k = int(np.argmin(score[m]))
                hits[m].append((truth, floors[k]))
                votes[m][k] += 1
        for m in methods:
            walk_hits[m].append(truth == floors[int(np.argmax(votes[m]))])
    for m in methods:
        a = np.array(hits[m])
        per = " ".join(f"F{f}:{100 * np.mean(a[a[:, 0] == f, 1] == f):.1f}" for f in floors)
        print(
            f"{name:6s} {m:18s} scans {100 * np.mean(a[:, 0] == a[:, 1]):5.1f} %  ({per})  "
            f"walk majority {100 * np.mean(walk_hits[m]):5.1f} %"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_building_options(ap, json_out=False)
    ap.add_argument("--sigma-db", type=float, default=2.0)
    args = ap.parse_args()
    for name, site in building_maps(args):
        run(name, site, args.sigma_db)
    return 0


if __name__ == "__main__":
    sys.exit(main())
