"""Measures fusion-level parameter sets (gates, sigmas, radii, what feeds what) on the shared real data, the
way the global defaults of ``[fusion]`` were chosen (docs/algorithms/fusion.md, "Tuning").

Every fold's site map and step models are built once from its training walks only (as ``indoornav evaluate``
does) and reused by every parameter set; only the fusion parameters change, so no set sees its test walks.

    python scripts/fusion_sweep.py [--data /work/shared/data] [--strategies dr+wifi+mm@dr+wifi,...] \
        [--init truth] [--set 'thesis: fusion.mm_sigma_m=10' --set 'mm5: fusion.mm_sigma_m=5' ...]

Prints, per parameter set and strategy: ILC loo mean / p75, IPIN folds mean / p75, IPIN cross-device p75 per
direction and the worse one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import indoornav
from indoornav import strategies as S
from indoornav.config import Config
from indoornav.datasets import discover
from indoornav.evaluate import LoadedWalk, check_fixes, default_reader, make_folds, score


def parse_set(spec: str) -> tuple[str, dict[str, dict[str, object]]]:
    name, _, body = spec.partition(":")
    sections: dict[str, dict[str, object]] = {}
    for item in filter(None, (s.strip() for s in body.split(","))):
        key, _, value = item.partition("=")
        sec, _, k = key.strip().partition(".")
        v: object
        try:
            v = int(value) if value.strip().lstrip("-").isdigit() else float(value)
        except ValueError:
            v = value.strip().strip('"')
        sections.setdefault(sec, {})[k] = v
    return name.strip(), sections


def config_of(sections: dict[str, dict[str, object]]) -> Config:
    lines = []
    for sec, kv in sections.items():
        lines.append(f"[{sec}]")
        for k, v in kv.items():
            lines.append(f"{k} = {v!r}".replace("'", '"'))
    return Config.from_toml("\n".join(lines), "<sweep>") if lines else Config.default()


def runs(data: Path, protocol: str, base: Config):
    """(fold, test walk, recording, model) for every test walk of every fold; models built once."""
    ds = discover(data)
    out = []
    for fold in make_folds(protocol, ds.walks):
        train = [LoadedWalk(w, default_reader) for w in fold.train]
        model = S.train_fusion(train, base)
        for w in fold.test:
            out.append((fold, w, default_reader(w.path), model))
    return out


MISMATCH: dict[str, list[int]] = {}


def errors(items, name: str, cfg: Config, init: str) -> dict[str, np.ndarray]:
    """Errors at the scored truth points, per test device. Also counts, per strategy, the used magnetic fixes
    inside the truth span and those more than 10 m from the truth (``MISMATCH``)."""
    by_device: dict[str, list[float]] = {}
    for fold, w, rec, model in items:
        i = S.Init.for_recording(init, rec)
        traj = S.run_engine(name, model, rec, cfg, i)
        fc = check_fixes(traj, rec.truth_t_s, rec.truth_xy_m)
        m = [d for s, u, d in zip(fc.source, fc.used, fc.truth_distance_m) if s == "mm" and u and np.isfinite(d)]
        acc = MISMATCH.setdefault(name, [0, 0])
        acc[0] += len(m)
        acc[1] += sum(d > 10.0 for d in m)
        sc = score(traj, rec.truth_t_s, rec.truth_xy_m, rec.truth_floor)
        # As the harness scores: with --init truth the truth points of the given start pose are left out.
        skip = S.scored_from(rec, init, cfg)
        e = sc.error_m[skip:]
        e = np.where(np.isnan(e), np.nan, e)
        by_device.setdefault(w.device, []).extend(e[np.isfinite(e)].tolist())
    return {k: np.asarray(v) for k, v in by_device.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="/work/shared/data")
    ap.add_argument("--strategies", default="dr+wifi+mm@dr+wifi")
    ap.add_argument("--init", default="truth", choices=["truth", "wifi"])
    ap.add_argument("--set", action="append", default=[], help="NAME: section.key=value, ...")
    ap.add_argument("--only", default="ilc-loo,ipin-folds,ipin-cd")
    a = ap.parse_args(argv)
    sets = [parse_set(s) for s in a.set] or [("default", {})]
    base = Config.default()
    data = Path(a.data)
    t0 = time.monotonic()
    want = a.only.split(",")
    cases = {}
    if "ilc-loo" in want:
        cases["ilc-loo"] = runs(data / "ilc2020-site2-F2", "loo", base)
    if "ipin-folds" in want:
        cases["ipin-folds"] = runs(data / "ipin2023-floor0", "folds", base)
    if "ipin-cd" in want:
        cases["ipin-cd"] = runs(data / "ipin2023-floor0", "cross-device", base)
    print(f"# walks read in {time.monotonic() - t0:.0f} s; init {a.init}", file=sys.stderr)
    print("set | strategy | ILC loo mean | ILC loo p75 | IPIN folds mean | IPIN folds p75 | IPIN cd p75 (per dir) | cd worse")
    for set_name, sections in sets:
        cfg = config_of(sections)
        for name in a.strategies.split(","):
            cells = []
            for case in ("ilc-loo", "ipin-folds"):
                if case in cases:
                    e = np.concatenate(list(errors(cases[case], name, cfg, a.init).values()))
                    cells += [f"{e.mean():.2f}", f"{np.percentile(e, 75):.2f}"]
                else:
                    cells += ["", ""]
            if "ipin-cd" in cases:
                per = errors(cases["ipin-cd"], name, cfg, a.init)
                p = {d: np.percentile(v, 75) for d, v in per.items()}
                cells += [" / ".join(f"{v:.2f}" for v in p.values()), f"{max(p.values()):.2f}"]
            else:
                cells += ["", ""]
            mm = MISMATCH.pop(name, [0, 0])
            if mm[0]:
                cells.append(f"used MM fixes {mm[0]}, {100 * mm[1] / mm[0]:.1f} % > 10 m")
            print(f"{set_name} | {name} | " + " | ".join(cells), flush=True)
    print(f"# {time.monotonic() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
