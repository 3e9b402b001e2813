"""A self-contained HTML report of an evaluation: opens offline, references nothing outside the file.

Everything is inline: the style sheet, a few lines of script (expand/collapse the per-walk details, and a
self-check that records script errors and undecodable images on ``<body>`` as ``data-js-errors`` and
``data-broken-images``), and the plots as ``data:image/png;base64`` URIs. A Content-Security-Policy meta tag
forbids the browser to fetch anything (``default-src 'none'``), so a stray external reference could not load
even if one slipped in.

Contents: the table like thesis 5-2/5-3, the CDF of every strategy (fig. 5-25), the cross-device directions,
the fixes per source, failures with their reasons, walks without truth, per-walk statistics and, per walk, the
trajectories on the floor plan (fig. 5-22) next to the error over time (fig. 5-24); then the folds, the
configuration and the version used, and the dataset's provenance.
"""

from __future__ import annotations

import base64
import html
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from . import plots
from . import strategies as strat
from .datasets import FloorPlanImage
from .evaluate.results import TABLE_ROWS, table_csv, table_markdown
from .evaluate.runner import Evaluation

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:1.5em auto;max-width:1100px;
 padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}
.wide{overflow-x:auto;max-width:100%}
th,td{border:1px solid #ccc;padding:.2em .5em;text-align:right;white-space:nowrap}td.wrap{white-space:normal}th{background:#f3f3f3}
td.l,th.l{text-align:left}tr.group td{border-top:2px solid #888}
.fail{color:#b00}.muted{color:#777}img{max-width:100%}pre{background:#f7f7f7;padding:.6em;overflow:auto;
 font-size:.8em;max-height:30em}details{margin:.3em 0}summary{cursor:pointer}
"""

# Records script errors and images that fail to decode, so a headless browser check can read them from the DOM.
_SCRIPT = """
(function(){
  var errors = 0;
  window.addEventListener('error', function(){ errors += 1;
    document.body && document.body.setAttribute('data-js-errors', String(errors)); }, true);
  window.addEventListener('load', function(){
    var broken = 0, imgs = document.images;
    for (var i = 0; i < imgs.length; i++) { if (!imgs[i].complete || imgs[i].naturalWidth === 0) broken += 1; }
    document.body.setAttribute('data-broken-images', String(broken));
    document.body.setAttribute('data-images', String(imgs.length));
    document.body.setAttribute('data-js-errors', String(errors));
    var b = document.getElementById('toggle-all');
    if (b) b.addEventListener('click', function(){
      var d = document.querySelectorAll('details.walk'), open = !(d.length && d[0].open);
      for (var j = 0; j < d.length; j++) d[j].open = open; });
  });
})();
"""

_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'"


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(v: Optional[float], digits: int = 1) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _pct(v: Optional[float]) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def _img(fig: Any, alt: str, dpi: int) -> str:
    data = base64.b64encode(plots.png_bytes(fig, dpi=dpi)).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{data}">'


def _column(name: str) -> str:
    return strat.info(name).column if name in strat.known() else name


#: Most strategy columns one table of the report holds; more are split into tables of equal size, so a run
#: of every strategy fits the page instead of running off its right edge.
MAX_TABLE_STRATEGIES = 6


def _chunks(names: list[str], most: int) -> list[list[str]]:
    """``names`` in consecutive groups of equal size (differing by at most one), none larger than ``most``."""
    if not names:
        return [[]]
    n = -(-len(names) // most)
    size = -(-len(names) // n)
    return [names[k : k + size] for k in range(0, len(names), size)]


def _summary_block(result: dict[str, Any], names: list[str], table_id: str) -> str:
    head = "".join(f"<th>{_e(_column(n))}</th>" for n in names)
    rows = []
    groups = [(d, "per_device") for d in result["devices"]] + [("Overall", "overall"), ("General", "general")]
    for group, kind in groups:
        stat_rows = list(TABLE_ROWS) + ([("coverage", "coverage")] if kind == "overall" else [])
        for i, (key, label) in enumerate(stat_rows):
            cells = []
            for n in names:
                s = result["strategies"][n]
                st = s["per_device"].get(group, {}) if kind == "per_device" else s[kind]
                v = st.get(key)
                cells.append(f"<td>{_pct(v) if key == 'coverage' else _num(v)}</td>")
            g = f'<td class="l" rowspan="{len(stat_rows)}">{_e(group)}</td>' if i == 0 else ""
            cls = ' class="group"' if i == 0 else ""
            rows.append(f'<tr{cls}>{g}<td class="l">{_e(label)}</td>{"".join(cells)}</tr>')
    return (
        f'<div class="wide"><table id="{table_id}"><thead><tr><th class="l">group</th><th class="l">statistic</th>'
        f'{head}</tr></thead><tbody>{"".join(rows)}</tbody></table></div>'
    )


def _summary_table(result: dict[str, Any]) -> str:
    """The table like thesis 5-2; with more than :data:`MAX_TABLE_STRATEGIES` strategies, several tables of
    the same rows (the first keeps the id ``summary``)."""
    parts = _chunks(list(result["strategies"]), MAX_TABLE_STRATEGIES)
    tables = "".join(
        _summary_block(result, names, "summary" if k == 0 else f"summary-{k + 1}") for k, names in enumerate(parts)
    )
    return (
        tables + '<p class="muted">Metres. Per device and overall: errors of all walks pooled. General: the RMS of the '
        "per-device values (thesis 3.4.2, table 3-5). Coverage: truth points with an estimate.</p>"
    )


def _stats_cells(s: dict[str, Any]) -> str:
    keys = ("n", "coverage", "mean_m", "rms_m", "p50_m", "p75_m", "p80_m", "p95_m", "max_m")
    out = []
    for k in keys:
        v = s.get(k)
        out.append(f"<td>{v}</td>" if k == "n" else f"<td>{_pct(v) if k == 'coverage' else _num(v)}</td>")
    return "".join(out)


_STATS_HEAD = "".join(
    f"<th>{h}</th>" for h in ("n", "coverage", "mean", "RMS", "p50", "p75", "p80", "p95", "max")
)


def _cross_device(result: dict[str, Any]) -> str:
    parts = []
    for n, s in result["strategies"].items():
        cd = s.get("cross_device")
        if not cd:
            continue
        worse = cd.get("worse") or {}
        rows = []
        for d in cd["directions"]:
            mark = " (worse)" if worse and d["fold"] == worse.get("fold") else ""
            rows.append(f'<tr><td class="l">{_e(n)}</td><td class="l">{_e(d["fold"])}{mark}</td>{_stats_cells(d)}</tr>')
        parts.append("".join(rows))
    if not parts:
        return ""
    return (
        "<h2>Cross-device directions</h2><table><thead><tr><th class=\"l\">strategy</th>"
        f'<th class="l">map -> test</th>{_STATS_HEAD}</tr></thead><tbody>{"".join(parts)}</tbody></table>'
        '<p class="muted">The worse direction is the one with the larger RMS.</p>'
    )


def _fixes(result: dict[str, Any]) -> str:
    rows = []
    for n, s in result["strategies"].items():
        for src, f in s["fixes"].items():
            why = ", ".join(f"{_e(k)}: {v}" for k, v in f["rejected_by"].items()) or "-"
            rows.append(
                f'<tr><td class="l">{_e(n)}</td><td class="l">{_e(src)}</td><td>{f["n"]}</td><td>{f["used"]}</td>'
                f'<td>{f["rejected"]}</td><td>{_pct(f["share_over_10m"])}</td><td class="l wrap">{why}</td></tr>'
            )
    if not rows:
        return "<h2>Position fixes</h2><p>No strategy offered position fixes.</p>"
    return (
        '<h2>Position fixes</h2><table><thead><tr><th class="l">strategy</th><th class="l">source</th><th>offered</th>'
        '<th>used</th><th>rejected</th><th>&gt; 10 m from truth</th><th class="l">rejected because</th></tr></thead>'
        f'<tbody>{"".join(rows)}</tbody></table><p class="muted">Distance to the truth position interpolated in '
        "time at the fix time (fixes outside the truth's time span are not compared).</p>"
    )


def _failures(result: dict[str, Any]) -> str:
    out = []
    fails = result["failures"]
    if fails:
        rows = "".join(
            f'<tr><td class="l">{_e(f["strategy"])}</td><td class="l">{_e(f["walk"])}</td>'
            f'<td class="l">{_e(f["fold"])}</td><td class="l fail wrap">{_e(f["reason"])}</td></tr>'
            for f in fails
        )
        out.append(
            f'<h2 class="fail">Failures ({len(fails)})</h2><table id="failures"><thead><tr><th class="l">strategy</th>'
            '<th class="l">walk</th><th class="l">fold</th><th class="l">reason</th></tr></thead>'
            f"<tbody>{rows}</tbody></table><p class=\"muted\">The truth points of these walks count as not covered.</p>"
        )
    if result["walks_without_truth"]:
        items = "".join(f"<li>{_e(w)}</li>" for w in result["walks_without_truth"])
        out.append(f"<h2>Walks without truth points (not scored)</h2><ul>{items}</ul>")
    return "".join(out)


def _per_walk_table(result: dict[str, Any]) -> str:
    names = list(result["strategies"])
    head = "".join(f'<th colspan="4">{_e(_column(n))}</th>' for n in names)
    sub = "".join("<th>cov.</th><th>mean</th><th>p75</th><th>max</th>" for _ in names)
    by_walk: dict[tuple[str, str], dict[str, Any]] = {}
    for n in names:
        for w in result["strategies"][n]["per_walk"]:
            by_walk.setdefault((w["fold"], w["walk"]), {"walk": w, "by": {}})["by"][n] = w
    rows = []
    for (fold, walk), entry in by_walk.items():
        w = entry["walk"]
        cells = []
        for n in names:
            s = entry["by"].get(n, {})
            if s.get("error"):
                cells.append(f'<td colspan="4" class="l fail" title="{_e(s["error"])}">failed</td>')
            elif s.get("no_truth"):
                cells.append('<td colspan="4" class="l muted">no truth</td>')
            else:
                cells.append(
                    f"<td>{_pct(s.get('coverage'))}</td><td>{_num(s.get('mean_m'))}</td>"
                    f"<td>{_num(s.get('p75_m'))}</td><td>{_num(s.get('max_m'))}</td>"
                )
        rows.append(
            f'<tr><td class="l"><a href="#walk-{_e(_anchor(fold, walk))}">{_e(walk)}</a></td>'
            f'<td class="l">{_e(w["device"])}</td><td>{w["n_truth"]}</td>{"".join(cells)}</tr>'
        )
    return (
        '<h2>Per walk</h2><div class="wide"><table id="per-walk"><thead><tr><th class="l" rowspan="2">walk</th>'
        f'<th class="l" rowspan="2">device</th><th rowspan="2">truth points</th>{head}</tr><tr>{sub}</tr></thead>'
        f'<tbody>{"".join(rows)}</tbody></table></div>'
    )


def _anchor(fold: str, walk: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in f"{fold}-{walk}")


@dataclass(frozen=True)
class _WalkFigure:
    """What one per-walk figure needs (picklable, so figures can be drawn in worker processes)."""

    truth_xy_m: np.ndarray
    tracks: dict
    errors: dict
    floor_plan: Optional[FloorPlanImage]
    title: str
    alt: str
    dpi: int


def _draw(spec: _WalkFigure) -> str:
    fig = plots.plot_walk(spec.truth_xy_m, spec.tracks, spec.errors, spec.floor_plan, title=spec.title)
    return _img(fig, spec.alt, spec.dpi)


def _draw_all(specs: list[Optional[_WalkFigure]], jobs: int) -> list[str]:
    todo = [(k, s) for k, s in enumerate(specs) if s is not None]
    out = [""] * len(specs)
    if jobs > 1 and len(todo) > 1:
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
            for (k, _), img in zip(todo, pool.map(_draw, [s for _, s in todo], chunksize=4)):
                out[k] = img
    else:
        for k, spec in todo:
            out[k] = _draw(spec)
    return out


def _walk_details(
    ev: Evaluation, result: dict[str, Any], dpi: int, max_figures: Optional[int], jobs: int = 1
) -> str:
    blocks, specs = [], []
    for k, w in enumerate(ev.walks):
        tracks, errors, lines = {}, {}, []
        for n in ev.strategies:
            r = w.runs.get(n)
            if r is None:
                continue
            if r.error:
                lines.append(f'<li class="fail">{_e(n)}: failed: {_e(r.error)}</li>')
                continue
            if r.trajectory is None or r.score is None:
                continue
            tracks[n] = (r.trajectory.x_m, r.trajectory.y_m)
            errors[n] = (r.score.truth_t_s, r.score.error_m)
            s = r.score.stats()
            notes = "; ".join(r.trajectory.notes)
            lines.append(
                f"<li>{_e(n)}: {s['n']} of {w.n_truth} truth points scored, mean {_num(s['mean_m'])} m, "
                f"p75 {_num(s['p75_m'])} m, max {_num(s['max_m'])} m, {len(r.trajectory)} epochs, "
                f"{len(r.trajectory.fix_t_s)} fixes{(' (' + _e(notes) + ')') if notes else ''}</li>"
            )
        if w.error:
            lines.append(f'<li class="fail">{_e(w.error)}</li>')
        if w.no_truth:
            lines.append('<li class="muted">no truth points: not scored</li>')
        want = (tracks or w.n_truth) and (max_figures is None or k < max_figures)
        specs.append(
            _WalkFigure(
                w.truth_xy_m,
                tracks,
                errors,
                w.walk.floor_plan,
                f"{w.walk.id} ({w.fold})",
                f"trajectories and errors of {w.walk.id}",
                dpi,
            )
            if want
            else None
        )
        blocks.append(
            (
                f'<details class="walk" id="walk-{_e(_anchor(w.fold, w.walk.id))}"><summary>{_e(w.walk.id)} '
                f'<span class="muted">{_e(w.walk.device)}, fold {_e(w.fold)}, {w.n_truth} truth points</span>'
                f"</summary><ul>{''.join(lines)}</ul>",
                "</details>",
            )
        )
    images = _draw_all(specs, jobs)
    return (
        '<h2>Walks</h2><p><button id="toggle-all" type="button">expand / collapse all</button> Trajectories on the '
        "floor plan with the truth points (triangles; the square is the start), and the error at each truth point "
        "over time.</p>" + "".join(head + img + tail for (head, tail), img in zip(blocks, images))
    )


def _folds(result: dict[str, Any]) -> str:
    rows = "".join(
        f'<tr><td class="l">{_e(f["name"])}</td><td>{len(f["train"])}</td>'
        f'<td class="l">{_e(", ".join(f["test"]))}</td></tr>'
        for f in result["folds"]
    )
    return (
        f'<details><summary>Folds ({len(result["folds"])}): each site map is built from its training walks only'
        '</summary><table><thead><tr><th class="l">fold</th><th>training walks</th><th class="l">test walks</th>'
        f"</tr></thead><tbody>{rows}</tbody></table></details>"
    )


def pooled_errors(ev: Evaluation) -> dict[str, np.ndarray]:
    """Every scored error of each strategy, pooled over the walks (m)."""
    out = {}
    for n in ev.strategies:
        parts = [w.runs[n].score.errors for w in ev.walks if n in w.runs and w.runs[n].score is not None]
        out[n] = np.concatenate(parts) if parts else np.zeros(0)
    return out


def cdf_figure(ev: Evaluation, result: dict[str, Any]) -> Any:
    """The CDF of all strategies (as thesis fig. 5-25)."""
    return plots.plot_cdf(
        {_column(n): e for n, e in pooled_errors(ev).items()},
        title=f"CDF of position errors, {result['dataset']} ({result['protocol']}, init {result['init']})",
    )


def render(
    ev: Evaluation,
    result: dict[str, Any],
    *,
    dpi: int = 72,
    max_walk_figures: Optional[int] = None,
    jobs: int = 1,
) -> str:
    """The report as one HTML string (per-walk figures drawn by ``jobs`` processes)."""
    cdf = cdf_figure(ev, result)
    config_json = json.dumps(result["config"], indent=1, sort_keys=True)
    n_fail = len(result["failures"])
    status = (
        f'<p class="fail">{n_fail} strategy run(s) failed; see Failures.</p>'
        if n_fail
        else "<p>Every strategy ran on every walk.</p>"
    )
    provenance = (
        f"<details><summary>Dataset provenance and citation</summary><pre>{_e(ev.dataset.provenance)}</pre></details>"
        if ev.dataset.provenance
        else ""
    )
    runtime = ", ".join(f"{_e(n)} {s['runtime_s']:.1f} s" for n, s in result["strategies"].items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>indoornav evaluation: {_e(result['dataset'])} ({_e(result['protocol'])}, init {_e(result['init'])})</title>
<style>{_CSS}</style><script>{_SCRIPT}</script></head>
<body data-js-errors="0">
<h1>indoornav evaluation: {_e(result['dataset'])}</h1>
<p>Protocol <b>{_e(result['protocol'])}</b>, initialisation <b>{_e(result['init'])}</b>,
{len(ev.walks)} test runs over {len(result['folds'])} fold(s), devices {_e(', '.join(result['devices']))};
indoornav {_e(result['version'])}. Errors are scored at the truth points only (the estimate interpolated in time to
each truth time).</p>
{status}
<h2>Position errors</h2>
{_summary_table(result)}
{_img(cdf, "CDF of position errors", 100)}
{_cross_device(result)}
{_fixes(result)}
{_failures(result)}
{_per_walk_table(result)}
{_walk_details(ev, result, dpi, max_walk_figures, jobs)}
<h2>Run</h2>
<p>Runtime per strategy (all walks): {runtime}; {result['jobs']} job(s), {result['elapsed_s']:.1f} s in all.
Dataset folder: <code>{_e(result['dataset_path'])}</code> (layout {_e(result['layout'])}).</p>
{_folds(result)}
<details><summary>Configuration used</summary><pre>{_e(config_json)}</pre></details>
{provenance}
</body></html>
"""


def write_report(
    ev: Evaluation,
    result: dict[str, Any],
    out_dir: Union[str, Path],
    *,
    dpi: int = 72,
    max_walk_figures: Optional[int] = None,
    jobs: int = 1,
) -> Path:
    """Writes ``index.html`` (self-contained), ``table.md``, ``table.csv``, ``cdf.png`` and ``evaluate.json`` into
    ``out_dir`` (created) and returns the path of ``index.html``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table.md").write_text(table_markdown(result), encoding="utf-8")
    (out / "table.csv").write_text(table_csv(result), encoding="utf-8")
    (out / "evaluate.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    plots.save(cdf_figure(ev, result), out / "cdf.png")
    page = out / "index.html"
    page.write_text(render(ev, result, dpi=dpi, max_walk_figures=max_walk_figures, jobs=jobs), encoding="utf-8")
    return page
