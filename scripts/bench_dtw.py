#!/usr/bin/env python3
"""Our DTW against dtaidistance's C implementation on the same profiles, in the same run.

Profiles look like magnetic profiles: smooth random sequences of 71-78 points (10 steps at 0.1 m), one
feature or the three features B, B_D, B_H. Every case first checks that both give the same cost
(dtaidistance returns sqrt of the accumulated squared cost, so its value is squared), then times both on
one core:

- pair: one DTW per Python call, so the call overhead counts (`indoornav.magnetic.dtw_cost` against
  `dtaidistance.dtw.distance_fast` / `dtw_ndim.distance_fast`);
- batch: one query against many candidates in one call (`dtw_cost_many` against
  `distance_matrix_fast(..., block=((0, 1), (1, N + 1)), parallel=False)`).

Banded cases use equal lengths, where our band w is dtaidistance's window w + 1 (for unequal lengths the two
define the band differently). Times are per DTW, both wall-clock and the thread's CPU time (robust when
other processes share the machine). Usage: `python scripts/bench_dtw.py [--quick]`.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from indoornav.magnetic import dtw_cost, dtw_cost_many

try:
    from dtaidistance import dtw, dtw_ndim
except ImportError:  # pragma: no cover - the comparison needs it
    sys.exit("dtaidistance is not installed: pip install dtaidistance (or the project's [compare] extra)")


def profiles(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    x = np.cumsum(rng.normal(size=(n + 6, dim)), axis=0)
    k = np.ones(7) / 7
    p = np.stack([np.convolve(x[:, j], k, mode="valid") for j in range(dim)], axis=1)[:n]
    return np.ascontiguousarray(p[:, 0] if dim == 1 else p)


def timed(fn, repeat: int) -> tuple[float, float]:
    """Best of `repeat` runs of fn(): (wall seconds, thread CPU seconds)."""
    best_wall, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.thread_time()
        fn()
        best_wall = min(best_wall, time.perf_counter() - w0)
        best_cpu = min(best_cpu, time.thread_time() - c0)
    return best_wall, best_cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer candidates and repeats")
    args = ap.parse_args()
    n_cands = 300 if args.quick else 2000
    repeat = 3 if args.quick else 7
    rng = np.random.default_rng(2015)

    rows = []
    for dim in (1, 3):
        for n, m, band in ((71, 78, None), (74, 74, 8), (74, 74, None)):
            query = profiles(rng, n, dim)
            cands = [profiles(rng, m, dim) for _ in range(n_cands)]
            window = None if band is None else band + 1
            win_kw = {} if window is None else {"window": window}
            theirs_pair = dtw.distance_fast if dim == 1 else dtw_ndim.distance_fast
            # Same costs first.
            ours = dtw_cost_many(query, cands, band=band)
            pair_kw = dict(win_kw, use_pruning=False) if dim == 1 else dict(win_kw)
            theirs = np.array([theirs_pair(query, c, **pair_kw) ** 2 for c in cands])
            rel = float(np.max(np.abs(ours - theirs) / np.maximum(theirs, 1e-12)))
            assert rel < 1e-9, f"costs differ (dim {dim}, {n}x{m}, band {band}): {rel}"

            def ours_pairs():
                for c in cands:
                    dtw_cost(query, c, band=band)

            def theirs_pairs():
                for c in cands:
                    theirs_pair(query, c, **win_kw)

            series = [query] + cands
            block = ((0, 1), (1, len(series)))
            if dim == 1:
                def theirs_batch():
                    dtw.distance_matrix_fast(series, block=block, compact=True, parallel=False, **win_kw)
            else:
                def theirs_batch():
                    dtw_ndim.distance_matrix_fast(series, ndim=dim, block=block, compact=True, parallel=False, **win_kw)

            def ours_batch():
                dtw_cost_many(query, cands, band=band)

            res = {}
            for name, fn in (("ours_pair", ours_pairs), ("theirs_pair", theirs_pairs),
                             ("ours_batch", ours_batch), ("theirs_batch", theirs_batch)):
                wall, cpu = timed(fn, repeat)
                res[name] = (wall / n_cands * 1e6, cpu / n_cands * 1e6)
            rows.append((dim, n, m, band, res))

    print(f"DTW per call, microseconds (best of {repeat}; {n_cands} candidates; wall / thread CPU)")
    print(f"{'dim':>3} {'n x m':>7} {'band':>4} | {'ours pair':>15} {'dtai pair':>15} {'ratio':>5} | "
          f"{'ours batch':>15} {'dtai batch':>15} {'ratio':>5}")
    for dim, n, m, band, r in rows:
        def cell(k):
            return f"{r[k][0]:7.2f} /{r[k][1]:6.2f}"
        pr = r["theirs_pair"][1] / r["ours_pair"][1]
        br = r["theirs_batch"][1] / r["ours_batch"][1]
        print(f"{dim:>3} {n:>3}x{m:<3} {str(band):>4} | {cell('ours_pair')} {cell('theirs_pair')} {pr:5.2f} | "
              f"{cell('ours_batch')} {cell('theirs_batch')} {br:5.2f}")
    print("ratio = dtaidistance CPU time / ours (above 1: ours is faster). Costs checked equal (rel < 1e-9).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
