"""The evaluation result as JSON (shape in docs/schemas/evaluate.schema.json) and as tables like the thesis's
5-2 and 5-3 (strategies as columns, mean / RMS / p75 / p80 as rows per device, overall, and the general row).

Pooling: per device and overall, the errors of all walks in the group are pooled before the statistics are
taken (so a long walk weighs more than a short one); coverage is scored truth points over all truth points of
the group's walks, including walks on which the strategy failed (their points are not covered). A walk that could
not be read has no known truth points and is only listed as a failure.
"""

from __future__ import annotations

import csv
import io
from typing import Any, Iterable, Optional

import numpy as np

from .. import __version__
from .. import strategies as strat
from ..config import config_as_dict
from .._core import Config
from .runner import Evaluation, WalkRun
from .scoring import SETTLED_AFTER_S, ipin_score_m, median_nees
from .stats import METRIC_KEYS, general_row, stats

TABLE_ROWS = (("mean_m", "Mean"), ("rms_m", "RMS"), ("p75_m", "p75"), ("p80_m", "p80"))


def _pooled(walks: Iterable[WalkRun], name: str) -> dict[str, Any]:
    errors, ipin, nees, n_truth, hits, covered, in_ellipse = [], [], [], 0, 0, 0, 0
    settled: dict[float, list[bool]] = {a: [] for a in SETTLED_AFTER_S}
    for w in walks:
        if w.error is not None and w.n_truth == 0:
            continue  # unreadable walk: unknown truth, listed under failures
        n_truth += w.n_truth
        r = w.runs.get(name)
        if r is not None and r.score is not None:
            errors.append(r.score.errors)
            ipin.append(r.score.ipin_errors)
            c = r.score.covered
            covered += int(np.count_nonzero(c))
            hits += int(np.count_nonzero(r.score.floor_hit[c]))
            in_ellipse += r.score.within_95_ellipse_count
            nees.append(r.score.scored_nees)
            for after_s, verdicts in settled.items():
                v = r.score.stays_under_after(after_s)
                if v is not None:
                    verdicts.append(v)
    e = np.concatenate(errors) if errors else np.zeros(0)
    out: dict[str, Any] = stats(e, n_truth)
    # Floors: the share of scored truth points on the right floor, and the IPIN score (p75 of the error plus
    # 15 m per floor of difference).
    out["floor_hit"] = hits / covered if covered else None
    out["ipin_score_m"] = ipin_score_m(np.concatenate(ipin)) if ipin else None
    # Honesty of the reported covariance: the share of scored truth points inside the estimate's 95 % ellipse.
    out["within_95_ellipse"] = in_ellipse / covered if covered else None
    # ... and by how much it is too wide or too narrow: the median NEES (2 ln 2 = 1.386 when honest).
    out["median_nees"] = median_nees(np.concatenate(nees)) if nees else None
    # Convergence: among the walks with truth that late, the share whose error stays under SETTLED_M from
    # that time after the log's start on.
    out["settled_share"] = {f"{a:g}s": (sum(v) / len(v) if v else None) for a, v in settled.items()}
    return out


def _walk_entry(w: WalkRun, name: str) -> dict[str, Any]:
    r = w.runs.get(name)
    if r is not None and r.score is not None:
        s = r.score.stats()
    else:
        s = stats(np.zeros(0), w.n_truth)
        s["floor_hit"] = None
        s["ipin_score_m"] = None
    entry: dict[str, Any] = {"walk": w.walk.id, "device": w.walk.device, "fold": w.fold}
    entry.update(s)
    entry["n_truth"] = w.n_truth
    entry["no_truth"] = w.no_truth
    entry["error"] = r.error if r is not None else w.error
    entry["elapsed_s"] = r.elapsed_s if r is not None else 0.0
    if r is not None and r.trajectory is not None:
        entry["epochs"] = len(r.trajectory)
        entry["notes"] = list(r.trajectory.notes)
    return entry


def _fixes(walks: Iterable[WalkRun], name: str) -> dict[str, Any]:
    from .scoring import SETTLED_AFTER_S, fix_summary

    return fix_summary([w.runs[name].fixes for w in walks if name in w.runs and w.runs[name].fixes is not None])


def strategy_result(ev: Evaluation, name: str) -> dict[str, Any]:
    info = strat.info(name)
    devices = sorted({w.walk.device for w in ev.walks})
    per_device = {d: _pooled([w for w in ev.walks if w.walk.device == d], name) for d in devices}
    per_fold = {f.name: _pooled([w for w in ev.walks if w.fold == f.name], name) for f in ev.folds}
    out: dict[str, Any] = {
        "label": info.label,
        "description": info.description,
        "overall": _pooled(ev.walks, name),
        "per_device": per_device,
        "general": general_row(per_device),
        "per_fold": per_fold,
        "per_walk": [_walk_entry(w, name) for w in ev.walks],
        "fixes": _fixes(ev.walks, name),
        "failed_walks": sorted({w.walk.id for w in ev.walks if name in w.runs and w.runs[name].error}),
        "runtime_s": float(sum(w.runs[name].elapsed_s for w in ev.walks if name in w.runs)),
    }
    if ev.protocol == "cross-device":
        directions = []
        for f in ev.folds:
            d = {"fold": f.name, "train_device": f.train_device, "test_device": f.test_device}
            d.update(per_fold[f.name])
            directions.append(d)
        scored = [d for d in directions if d["rms_m"] is not None]
        worse = max(scored, key=lambda d: d["rms_m"]) if scored else None
        out["cross_device"] = {"directions": directions, "worse": worse, "worse_by": "rms_m"}
    return out


def to_json(ev: Evaluation) -> dict[str, Any]:
    """The evaluation as the JSON object of the issue (plus extra keys; see docs/evaluation.md)."""
    return {
        "dataset": ev.dataset.name,
        "protocol": ev.protocol,
        "init": ev.init,
        "strategies": {name: strategy_result(ev, name) for name in ev.strategies},
        "dataset_path": str(ev.dataset.root),
        "layout": ev.dataset.layout,
        # The floors of the truth points over all walks (more than one: a building; the tables add the floor
        # rows).
        "test_every": ev.test_every,
        "truth_floors": sorted({int(f) for w in ev.walks for f in np.asarray(w.truth_floor).reshape(-1)}),
        "devices": ev.dataset.devices,
        "version": __version__,
        "jobs": ev.jobs,
        "elapsed_s": ev.elapsed_s,
        "folds": [
            {
                "name": f.name,
                "train": [w.id for w in f.train],
                "test": [w.id for w in f.test],
                "train_device": f.train_device,
                "test_device": f.test_device,
            }
            for f in ev.folds
        ],
        "walks_without_truth": ev.walks_without_truth,
        "failures": ev.failures,
        "config": config_as_dict(Config.from_toml(ev.config_toml, "<evaluate>")),
    }


# --- tables ------------------------------------------------------------------------------------------------


def _table_rows(result: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """Header and rows (group, statistic, value per strategy) from the JSON result."""
    names = list(result["strategies"])
    header = ["group", "statistic"] + [strat.info(n).column if n in strat.known() else n for n in names]
    groups: list[tuple[str, str]] = [(d, "per_device") for d in result["devices"]]
    rows: list[list[Any]] = []

    def stat_of(name: str, group: str, kind: str) -> dict[str, Any]:
        s = result["strategies"][name]
        if kind == "per_device":
            return s["per_device"].get(group, {})
        return s[kind]

    for group, kind in groups + [("Overall", "overall"), ("General", "general")]:
        for key, label in TABLE_ROWS:
            rows.append([group, label] + [stat_of(n, group, kind).get(key) for n in names])
        if kind == "overall":
            rows.append([group, "coverage"] + [stat_of(n, group, kind).get("coverage") for n in names])
            if len(result.get("truth_floors", [])) > 1:  # a building: the floors and the IPIN score
                rows.append([group, "floor hit"] + [stat_of(n, group, kind).get("floor_hit") for n in names])
                rows.append([group, "IPIN score"] + [stat_of(n, group, kind).get("ipin_score_m") for n in names])
    return header, rows


_SHARE_ROWS = ("coverage", "floor hit")


def _fmt(v: Optional[float], key: str, digits: int) -> str:
    if v is None:
        return ""
    if key in _SHARE_ROWS:
        return f"{100 * v:.0f} %"
    return f"{v:.{digits}f}"


def table_markdown(result: dict[str, Any], digits: int = 1) -> str:
    """A Markdown table like thesis tables 5-2/5-3 (metres; the general row is the RMS over devices)."""
    header, rows = _table_rows(result)
    lines = [
        f"Position errors (m), dataset {result['dataset']}, protocol {result['protocol']}, init {result['init']}",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "|".join(["---", "---"] + ["---:"] * (len(header) - 2)) + "|",
    ]
    prev = None
    for r in rows:
        group = r[0] if r[0] != prev else ""
        prev = r[0]
        key = r[1] if r[1] in _SHARE_ROWS else "m"
        cells = [_fmt(v, key, digits) or "-" for v in r[2:]]
        lines.append("| " + " | ".join([group, r[1]] + cells) + " |")
    lines.append("")
    lines.append("General: RMS of the per-device values (thesis 3.4.2, table 3-5).")
    return "\n".join(lines) + "\n"


def table_csv(result: dict[str, Any]) -> str:
    """The same table as CSV (metres, three decimals; empty where there is no value)."""
    header, rows = _table_rows(result)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow(r[:2] + ["" if v is None else (f"{v:.4f}" if r[1] in _SHARE_ROWS else f"{v:.3f}") for v in r[2:]])
    return buf.getvalue()


__all__ = ["to_json", "strategy_result", "table_markdown", "table_csv", "METRIC_KEYS"]
