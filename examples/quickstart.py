"""indoornav in one page: survey logs -> site map -> a positioned walk -> error table -> plot.

Runs on the Microsoft sample shipped in data/ (about half a minute on 2 cores):

    python examples/quickstart.py [OUT_DIR]          # default out/quickstart

Every walk but one is a survey walk (walks with waypoints make the map); the one left out is positioned as a
phone would be, by three strategies, and scored at its own waypoints (the start, which it is given, is not).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import indoornav
from indoornav.evaluate.scoring import score
from indoornav.geo import georef_for
from indoornav.io import read
from indoornav.locate import prepare
from indoornav.mapplots import draw_floor_plan
from indoornav.survey import build_site_map, save_site_map

REPO = Path(__file__).resolve().parent.parent
LOGS = REPO / "data" / "ilc2020-site2-F2" / "data" / "site2" / "F2" / "path_data_files"
WALK = "5dd60eced48f840006f14c55.txt.gz"  # the walk to position: the sample's longest (13 waypoints, 67 s)
STRATEGIES = ["dr", "dr+wifi", "dr+wifi+mm@dr+wifi"]  # thesis A (steps only), C (+WiFi), H (+magnetic)


def main(out_dir: Path) -> int:
    out_dir.mkdir(parents=True, exist_ok=True)
    walk_log = LOGS / WALK
    survey_logs = sorted(p for p in LOGS.glob("*.txt.gz") if p != walk_log)

    # 1. Survey walks -> site map (WiFi and magnetic reference points, APs), saved as one SQLite file.
    site = build_site_map(survey_logs)
    save_site_map(site, out_dir / "site.db")
    print(f"site map: {len(site.walks)} walks, {site.wifi_rp_count} WiFi RPs, {site.mag_rp_count} magnetic RPs")

    # 2. Position the held-out walk, from its first waypoint (init="truth"), with each strategy.
    rec = read(walk_log)
    prepared = prepare(site)  # radio map and magnetic index, built once for every strategy
    tracks = {name: indoornav.locate(prepared, rec, name) for name in STRATEGIES}

    # 3. Error table at the walk's waypoints, the first (the given start) left out.
    print(f"\n{'strategy':<20} {'n':>3} {'mean_m':>7} {'p75_m':>7} {'max_m':>7}")
    for name, traj in tracks.items():
        s = score(traj, rec.truth_t_s[1:], rec.truth_xy_m[1:], rec.truth_floor[1:]).stats()
        print(f"{name:<20} {s['n']:>3} {s['mean_m']:>7.2f} {s['p75_m']:>7.2f} {s['max_m']:>7.2f}")

    # 4. Outputs other tools read: CSV in site metres, GeoJSON in WGS84 (this floor's geojson_map.json
    #    places the plan on the globe), and a pandas DataFrame when pandas is installed.
    best = tracks["dr+wifi+mm@dr+wifi"]
    best.to_csv(out_dir / "walk.csv")
    geo = best.to_geojson(georef_for(site, rec))
    lon_deg, lat_deg = geo["features"][0]["geometry"]["coordinates"][0]
    print(f"\nwalk.csv: {len(best)} epochs; the track starts at {lat_deg:.6f} N, {lon_deg:.6f} E")

    # 5. Plot the tracks on the floor plan (matplotlib without pyplot: nothing global is touched).
    fig = Figure(figsize=(9.0, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_floor_plan(ax, site, alpha=0.5)
    for name, traj in tracks.items():
        ax.plot(traj.x_m, traj.y_m, lw=1.2, label=name)
    truth = np.asarray(rec.truth_xy_m)
    ax.plot(truth[:, 0], truth[:, 1], "k^--", ms=5, lw=0.8, label="waypoints")
    pad_m = 10.0
    ax.set_xlim(truth[:, 0].min() - pad_m, truth[:, 0].max() + pad_m)
    ax.set_ylim(truth[:, 1].min() - pad_m, truth[:, 1].max() + pad_m)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    fig.subplots_adjust(left=0.1, right=0.72)
    fig.savefig(out_dir / "walk.png", dpi=100)
    print(f"plot: {out_dir / 'walk.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "out" / "quickstart"))
