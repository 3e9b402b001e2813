#!/usr/bin/env python3
"""How much of a difference is a difference: the same evaluation run with several seeds of the particle
filter's generator, per seed and summarised (mean, range, standard deviation over the seeds).

`pf` is deterministic for its seed (``particle.rng_seed``), but a different seed draws other particles,
and on the shared floors from nothing that alone moves a dataset's mean by about as much as most variants
of the filter do (docs/algorithms/cold-start.md, "The seed's share of a difference"). Compare a variant
with the default by their means over the same seeds, never by one run each.

    python scripts/seed_spread.py DATASET_DIR [--protocol loo] [--strategies pf] [--init none] \
        [--seeds 3] [--config VARIANT.toml] [--test-every N] [--jobs 2] [--json OUT.json]

``--seeds N`` runs the configured seed first, then the seeds 1 .. N-1 (so the first row is the figure an
ordinary run gives). Each run scores the strategies as ``indoornav evaluate`` does.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path
from typing import Any, Optional

from indoornav import Config, load_config
from indoornav.datasets import discover
from indoornav.evaluate import evaluate, strategy_result

SEED_LINE = re.compile(r"^rng_seed\s*=\s*\d+\s*$", re.MULTILINE)
FIGURES = ("mean_m", "p75_m", "within_95_ellipse", "coverage")


def with_seed(config: Config, seed: int) -> Config:
    """``config`` with the particle filter's seed replaced (every other key as it is)."""
    text, count = SEED_LINE.subn(f"rng_seed = {seed}", config.to_toml())
    if count != 1:
        raise SystemExit(f"expected one rng_seed key in the configuration, found {count}")
    return Config.from_toml(text, "<seed_spread>")


def configured_seed(config: Config) -> int:
    match = SEED_LINE.search(config.to_toml())
    if match is None:
        raise SystemExit("no rng_seed key in the configuration")
    return int(match.group(0).split("=")[1])


def seeds_to_run(config: Config, count: int) -> list[int]:
    first = configured_seed(config)
    rest = [s for s in range(1, count + 1) if s != first]
    return [first] + rest[: count - 1]


def summary(values: list[Optional[float]]) -> dict[str, Optional[float]]:
    """Mean, min, max and sample standard deviation of the seeds' values (None where a seed had none)."""
    vs = [v for v in values if v is not None]
    if not vs:
        return {"mean": None, "min": None, "max": None, "stdev": None}
    return {
        "mean": statistics.fmean(vs),
        "min": min(vs),
        "max": max(vs),
        "stdev": statistics.stdev(vs) if len(vs) > 1 else None,
    }


def spread(
    dataset: Path,
    protocol: str,
    strategies: list[str],
    init: str,
    seeds: list[int],
    config: Config,
    test_every: int = 1,
    jobs: int = 1,
) -> dict[str, Any]:
    """Per seed and strategy the overall figures of one evaluation, and their summary over the seeds."""
    ds = discover(dataset)
    runs = []
    for seed in seeds:
        ev = evaluate(
            ds, protocol, strategies, init=init, config=with_seed(config, seed), jobs=jobs, test_every=test_every,
            progress=False,
        )
        row: dict[str, Any] = {"seed": seed}
        for name in strategies:
            res = strategy_result(ev, name)
            row[name] = {k: res["overall"].get(k) for k in FIGURES}
            row[name]["walk_mean_m"] = {w["walk"]: w.get("mean_m") for w in res.get("per_walk", [])}
        runs.append(row)
        print(f"seed {seed}: " + "; ".join(f"{n} mean {_fmt(row[n]['mean_m'])} m" for n in strategies), file=sys.stderr)
    over = {n: {k: summary([r[n][k] for r in runs]) for k in FIGURES} for n in strategies}
    return {"dataset": str(dataset), "protocol": protocol, "init": init, "seeds": seeds, "runs": runs,
            "summary": over, "walks_that_move": {n: walks_that_move(runs, n) for n in strategies}}


def walks_that_move(runs: list[dict[str, Any]], name: str, count: int = 5) -> list[dict[str, Any]]:
    """The walks whose mean error moves most between the seeds (where a dataset's spread comes from)."""
    walks = sorted({w for r in runs for w in r[name]["walk_mean_m"]})
    rows = []
    for w in walks:
        means = [r[name]["walk_mean_m"].get(w) for r in runs]
        vs = [v for v in means if v is not None]
        if len(vs) == len(runs):
            rows.append({"walk": w, "mean_m_by_seed": means, "range_m": max(vs) - min(vs)})
    rows.sort(key=lambda r: -r["range_m"])
    return rows[:count]


def _fmt(v: Optional[float], digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def render(result: dict[str, Any]) -> str:
    lines = [f"{result['dataset']} ({result['protocol']}, --init {result['init']}), seeds {result['seeds']}"]
    for name, figs in result["summary"].items():
        lines.append(f"{name}:")
        lines.append("| figure | " + " | ".join(f"seed {r['seed']}" for r in result["runs"]) + " | mean | range | stdev |")
        lines.append("|---|" + "---:|" * (len(result["runs"]) + 3))
        for k in FIGURES:
            s = figs[k]
            rng = None if s["min"] is None else s["max"] - s["min"]
            cells = [_fmt(r[name][k]) for r in result["runs"]]
            lines.append(f"| {k} | " + " | ".join(cells) + f" | {_fmt(s['mean'])} | {_fmt(rng)} | {_fmt(s['stdev'])} |")
        moving = result["walks_that_move"][name]
        if moving:
            lines.append("walks whose mean moves most between the seeds (m, by seed):")
            for w in moving:
                lines.append(f"  {w['walk']}: " + " / ".join(_fmt(v, 2) for v in w["mean_m_by_seed"]))
    return "\n".join(lines)


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--protocol", default="loo")
    ap.add_argument("--strategies", default="pf")
    ap.add_argument("--init", default="none", choices=["none", "truth"])
    ap.add_argument("--seeds", type=int, default=3, help="seeds to run (at least 2; default 3)")
    ap.add_argument("--config", type=Path, help="TOML file overriding some defaults (the variant to measure)")
    ap.add_argument("--test-every", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the result as JSON")
    a = ap.parse_args(argv)
    if a.seeds < 2:
        ap.error("--seeds must be at least 2: one seed says nothing about the spread")
    config = load_config(a.config)
    result = spread(
        a.dataset, a.protocol, [s.strip() for s in a.strategies.split(",") if s.strip()], a.init,
        seeds_to_run(config, a.seeds), config, a.test_every, a.jobs,
    )
    print(render(result))
    if a.json:
        tmp = a.json.with_name(a.json.name + ".tmp")
        tmp.write_text(json.dumps(result, indent=2))
        tmp.replace(a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
