"""``indoornav map-plot SITE.db --out DIR``: magnetic intensity (fig. 4-4), weighted AP count (fig. 5-12), AP
estimates with ellipses (fig. 5-13) and survey quality, drawn over the floor plan where there is one."""

from __future__ import annotations

import argparse

from . import _outputs


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("map-plot", help="plot a site map (magnetic intensity, weighted AP count, APs, quality) as PNGs")
    p.add_argument("map", metavar="SITE.db", help="site-map file")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files (created if needed)")
    p.add_argument("--image-dir", action="append", default=[], metavar="DIR", help="where to look for the floor-plan image")
    p.add_argument("--dpi", type=int, default=100, help="resolution of the PNGs (default 100)")
    return p


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from ..mapplots import find_floor_image, save_map_plots
    from ..survey import load_site_map

    _outputs.check(("--out", args.out, _outputs.folder_problem(args.out, [args.map])))
    site = load_site_map(args.map)
    written = save_map_plots(site, args.out, search_dirs=args.image_dir, dpi=args.dpi)
    _outputs.require(bool(written), f"the site map {args.map} has nothing to draw; no plot written")
    if site.floor_plan and find_floor_image(site, args.image_dir) is None:
        print(f"note: floor-plan image {site.floor_plan['image_path']} not found; plots drawn without it (use --image-dir)")
    for p in written:
        print(p)
    return 0
