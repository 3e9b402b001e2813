"""``indoornav map-info SITE.db [--json [FILE|-]] [--quality]``: what a site map holds and how good it is."""

from __future__ import annotations

import argparse
from typing import Any

from .._core import InputError
from ..config import load_config
from . import _cli, _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "map-info",
        help="describe a site-map file: counts, frame, config, version, survey quality",
        description="Describe a site map: what it holds (walks, RPs, APs), its frame and floor plan, the "
        "configuration and software it was built with, and (--quality) how good the survey is.",
        **_cli.examples(
            "indoornav map-info site.db --quality",
            "indoornav map-info site.db --json - | python3 -m json.tool   # a bare --json prints JSON too",
        ),
    )
    p.add_argument("map", metavar="SITE.db", nargs="?", help="site-map file")
    _cli.add_json(p, "everything, with the survey-quality report,", bare_means_stdout=True)
    p.add_argument("--quality", action="store_true", help="also print the survey-quality report as text")
    p.add_argument("--cells", action="store_true", help="with --json: list every thin cell and hull corner")
    p.add_argument("--config", metavar="FILE", help="TOML file with the quality settings ([survey] quality_*)")
    return p


def _fmt(v: Any, unit: str = "", digits: int = 2) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}f}{unit}"
    return f"{v}{unit}"


def _print_text(s: dict[str, Any], quality: bool) -> None:
    print(f"site map      {s.get('path', '')}")
    print(f"site          {s['site'] or '(unnamed)'}")
    print(f"frame         {s['frame']['description'] or '(no description)'}", end="")
    if s["frame"]["origin_lat_deg"] is not None:
        print(f"  origin {s['frame']['origin_lat_deg']:.7f}, {s['frame']['origin_lon_deg']:.7f}", end="")
    print()
    fp = s["floor_plan"]
    print(f"floor plan    {fp['image_path']} ({fp['width_m']:.1f} x {fp['height_m']:.1f} m)" if fp else "floor plan    none")
    print(f"floors        {', '.join(str(f) for f in s['floors']) or 'none'}")
    tr = s["floor_transitions"]
    if tr or s["storey_height_m"] is not None:
        kinds = ", ".join(sorted({f"{t['floor_from']} -> {t['floor_to']}" for t in tr}))
        height = _fmt(s["storey_height_m"], " m")
        print(f"transitions   {len(tr)} floor change(s) in the survey ({kinds or 'none'}); storey height {height}")
    print(f"walks         {s['walks']} ({s['truth_points']} truth points; devices: {', '.join(s['devices']) or 'unknown'})")
    r = s["labelling_residual_rms_m"]
    print(f"labelling     residual RMS per walk: median {_fmt(r['median'], ' m')}, max {_fmt(r['max'], ' m')}")
    print(f"magnetic RPs  {s['mag_rps']} on {s['mag_paths']} paths ({s['mag_rps_at_steps']} at steps)")
    print(f"WiFi RPs      {s['wifi_rps']} ({s['rss_entries']} RSS entries)")
    flags = ", ".join(f"{k} {v}" for k, v in s["aps_by_flag"].items())
    print(f"APs           {s['aps']} ({flags})")
    if "size_bytes" in s:
        print(f"size on disk  {s['size_bytes'] / 1e6:.2f} MB")
    print(f"schema        version {s['schema_version']}, written by indoornav {s['software_version']}")
    cfg = s.get("config", {})
    sv = cfg.get("survey", {}) if isinstance(cfg, dict) else {}
    av = cfg.get("aps", {}) if isinstance(cfg, dict) else {}
    if sv:
        print(
            f"config        survey.mag_rp_spacing_m = {sv.get('mag_rp_spacing_m')}, "
            f"aps.min_observations_count = {av.get('min_observations_count')} (map-info --json shows all)"
        )
    if quality and "survey_quality" in s:
        q = s["survey_quality"]
        print("survey quality")
        for f in q["floors"]:
            print(
                f"  floor {f['floor']}: walked hull {_fmt(f['hull_area_m2'], ' m2', 0)}, path {_fmt(f['path_length_m'], ' m', 0)}, "
                f"{_fmt(f['mag_rps_per_m'], ' mag RPs/m', 1)}, {_fmt(f['wifi_rps_per_100m2'], ' WiFi RPs/100 m2', 2)}"
            )
            print(
                f"    coverage within {q['coverage_radius_m']:g} m ({q['cell_m']:g} m cells): magnetic "
                f"{_fmt(None if f['mag_coverage_ratio'] is None else 100 * f['mag_coverage_ratio'], ' %', 0)}, WiFi "
                f"{_fmt(None if f['wifi_coverage_ratio'] is None else 100 * f['wifi_coverage_ratio'], ' %', 0)}; "
                f"thin cells {f['thin_cells']} of {f['cells_in_hull']}"
            )
        a, wa = q["aps_per_scan"], q["weighted_aps_per_scan"]
        print(f"  APs per scan: median {_fmt(a['p50'], '', 0)} (p10 {_fmt(a['p10'], '', 0)}, max {_fmt(a['max'], '', 0)}); "
              f"weighted (fig. 5-12) median {_fmt(wa['p50'], '', 1)}")
        m = q["magnetic"]
        br = m["b_range_ut"]
        print(
            f"  magnetic: B {_fmt(m['b_min_ut'], '', 1)}..{_fmt(m['b_max_ut'], ' uT', 1)}; over {m['windows']} 10-step windows the B range "
            f"is median {_fmt(br['p50'], ' uT', 1)} (p10 {_fmt(br['p10'], '', 1)}, p90 {_fmt(br['p90'], '', 1)}); "
            f"{_fmt(None if m['distinctive_ratio'] is None else 100 * m['distinctive_ratio'], ' %', 0)} reach {_fmt(m['min_range_ut'], ' uT', 0)}"
        )
        models = q.get("magnetic_error_model") or []
        if not models:
            print("  magnetic fixes, leave one walk out: too few walks or matches for a model on any floor")
        for e in models:
            verdict = "used by structures 1, 2 and pf" if e["beats_chance"] else "no better than chance: structures 1, 2 and pf do not match"
            print(
                f"  magnetic fixes on floor {e['floor']}, leave one walk out: {e['matched']} of {e['tried']} profiles matched, "
                f"median error {_fmt(e['median_error_m'], ' m')} (chance {_fmt(e['chance_median_error_m'], ' m')} in a "
                f"{_fmt(e['search_radius_m'], ' m', 0)} circle), sigma {_fmt(e['sigma_m'], ' m')}: {verdict}"
            )


def run(args: argparse.Namespace) -> int:
    from ..survey import load_site_map, map_statistics

    _cli.take_bare_json_input(args, "map")
    if not args.map:
        raise InputError("no SITE.db given (indoornav map-info --help)")
    json_out = _cli.json_file(args)
    _outputs.check(("--json", json_out, _outputs.file_problem(json_out, [args.map])))
    site = load_site_map(args.map)
    config = load_config(args.config) if args.config else None
    stats = map_statistics(site, args.map, config=config, quality=args.json or args.quality, cells=args.cells)
    if args.json:
        _cli.emit_json(args, stats, indent=1)
    else:
        _print_text(stats, args.quality)
    return 0
