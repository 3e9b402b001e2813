"""GeoJSON is RFC 7946: WGS84 longitude/latitude from the site's georeference (IPIN: the map's .cal origin;
Microsoft: the floor's geojson_map.json, checked against floor_info.json), geometry null where there is no
position, and a clear refusal, pointing to CSV, for a site without a georeference."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

import eval_doubles as D
from indoornav import InputError, io
from indoornav.cli import main
from indoornav.geo import Georef, NoGeoreferenceError, georef_for
from indoornav.trajectory import Trajectory

IPIN_DIR = "ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"
ILC_FLOOR = "ilc2020-site2-F2/data/site2/F2"
# Museum Industriekultur, Nuremberg (the IPIN 2023 Track 3 building).
MUSEUM_LAT_DEG, MUSEUM_LON_DEG = 49.4615, 11.1110


def _posi(path: Path) -> np.ndarray:
    """(lat, lon) of every POSI line of an IPIN log, read straight from the text."""
    rows = []
    with gzip.open(path, "rt", encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("POSI;"):
                parts = line.split(";")
                rows.append((float(parts[3]), float(parts[4])))
    return np.array(rows)


def _distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    r = 6_371_000.0
    dlat, dlon = math.radians(lat2 - lat1), math.radians(lon2 - lon1)
    a = math.sin(dlat / 2) ** 2 + math.cos(math.radians(lat1)) * math.cos(math.radians(lat2)) * math.sin(dlon / 2) ** 2
    return 2 * r * math.asin(math.sqrt(a))


def check_rfc7946(doc: dict) -> int:
    """Every geometry is null or finite WGS84 positions of the right shape; returns the positions seen."""
    assert doc["type"] == "FeatureCollection" and "crs" not in doc
    seen = 0
    for f in doc["features"]:
        assert f["type"] == "Feature" and isinstance(f["properties"], dict)
        g = f["geometry"]
        if g is None:
            continue
        coords = [g["coordinates"]] if g["type"] == "Point" else g["coordinates"]
        assert g["type"] in ("Point", "LineString")
        if g["type"] == "LineString":
            assert len(coords) >= 2
        for pos in coords:
            assert len(pos) == 2 and all(isinstance(v, float) and math.isfinite(v) for v in pos), pos
            assert -180 <= pos[0] <= 180 and -90 <= pos[1] <= 90
            seen += 1
    return seen


def test_the_tangent_plane_inverse_gives_back_the_ipin_landmarks(sample_data):
    log = sorted((sample_data / IPIN_DIR).glob("*.txt.gz"))[0]
    rec = io.read(log)
    g = georef_for(None, rec)
    assert g.kind == "tangent-plane"
    lon, lat = g.to_lonlat(rec.truth_xy_m[:, 0], rec.truth_xy_m[:, 1])
    posi = _posi(log)
    assert len(posi) == len(rec.truth_t_s) > 5
    # The reader's order is by time, as in the file; each landmark comes back to well under 1 cm.
    err_m = [_distance_m(a, b, c, d) for (a, b), c, d in zip(posi, lat, lon)]
    assert max(err_m) < 0.005, err_m


def test_an_ipin_walk_lands_on_the_nuremberg_museum_as_rfc7946(sample_data, tmp_path, capsys):
    log = sorted((sample_data / IPIN_DIR).glob("*.txt.gz"))[0]
    out = tmp_path / "walk.geojson"
    assert main(["locate", "-", str(log), "--strategy", "dr", "--init", "truth", "--out", str(out), "--json", "-"]) == 0
    summary = json.loads(capsys.readouterr().out)  # stdout holds the JSON summary and nothing else
    assert summary["georef"]["kind"] == "tangent-plane" and summary["epochs"] > 100
    text = out.read_text()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in GeoJSON"))
    assert check_rfc7946(doc) > 100
    track = doc["features"][0]
    assert track["properties"]["kind"] == "track" and track["geometry"]["type"] == "LineString"
    for lon, lat in track["geometry"]["coordinates"]:
        assert _distance_m(lat, lon, MUSEUM_LAT_DEG, MUSEUM_LON_DEG) < 300
    n = len(track["geometry"]["coordinates"])
    for key in ("t_s", "unix_time_s", "epoch_kind", "floor", "cov_ee_m2", "cov_en_m2", "cov_nn_m2"):
        assert len(track["properties"][key]) == n, key
    assert all(v >= 0 for v in track["properties"]["cov_ee_m2"])


def test_the_ilc_plan_frame_is_placed_by_its_geojson_map_and_checked(sample_data, tmp_path):
    floor = sample_data / ILC_FLOOR
    g = Georef.from_ilc_geojson(floor / "geojson_map.json")
    assert g.kind == "ilc-plan"
    info = json.loads((floor / "floor_info.json").read_text())["map_info"]
    # The plan's far corner is the outline box's north-east corner.
    lon1, lat1 = g.to_lonlat(info["width"], info["height"])
    outline = json.loads((floor / "geojson_map.json").read_text())["features"][0]["geometry"]["coordinates"]
    pts = np.array([p for poly in outline for ring in poly for p in ring])
    assert lon1 == pytest.approx(pts[:, 0].max(), abs=1e-9) and lat1 == pytest.approx(pts[:, 1].max(), abs=1e-9)
    # A mall in Hangzhou.
    assert 120.1 < g.lon0_deg < 120.2 and 30.2 < g.lat0_deg < 30.4
    # A floor_info.json that disagrees with the outline is refused, naming both files.
    bad = tmp_path / "floor"
    bad.mkdir()
    (bad / "geojson_map.json").write_text((floor / "geojson_map.json").read_text())
    (bad / "floor_info.json").write_text(json.dumps({"map_info": {"width": 300.0, "height": 219.7}}))
    with pytest.raises(InputError, match=r"geojson_map.json.*floor_info.json"):
        Georef.from_ilc_geojson(bad / "geojson_map.json")


def test_ilc_waypoints_fall_inside_the_floor_outline(sample_data):
    floor = sample_data / ILC_FLOOR
    from matplotlib.path import Path as Polygon

    rec = io.read(sorted((floor / "path_data_files").glob("*.txt.gz"))[0])
    lon, lat = georef_for(None, rec).to_lonlat(rec.truth_xy_m[:, 0], rec.truth_xy_m[:, 1])
    outline = json.loads((floor / "geojson_map.json").read_text())["features"][0]["geometry"]["coordinates"]
    inside = np.zeros(len(lon), dtype=bool)
    for poly in outline:
        inside |= Polygon(np.array(poly[0])).contains_points(np.c_[lon, lat])
    assert inside.all()


def test_fixes_without_a_position_have_null_geometry_never_null_coordinates():
    n = 3
    traj = Trajectory(
        strategy="x",
        t_s=np.arange(n, dtype=float),
        x_m=np.array([0.0, 1.0, np.nan]),
        y_m=np.array([0.0, 1.0, np.nan]),
        floor=np.zeros(n, dtype=int),
        heading_rad=np.zeros(n),
        cov_xy_m2=np.tile(np.eye(2), (n, 1, 1)),
        fix_t_s=np.array([0.5, 1.5]),
        fix_source=["wifi", "wifi"],
        fix_x_m=np.array([np.nan, 2.0]),
        fix_y_m=np.array([np.nan, 2.0]),
        fix_sigma_m=np.array([np.nan, 3.0]),
        fix_used=np.array([False, True]),
        fix_reason=["no_position", "used"],
        fix_innovation_m=np.array([np.nan, 0.5]),
        fix_cost=np.array([np.nan, 1.0]),
        kind=["start", "step", "step"],
    )
    doc = traj.to_geojson(Georef.from_origin(MUSEUM_LAT_DEG, MUSEUM_LON_DEG))
    assert check_rfc7946(doc) == 3
    assert doc["features"][0]["properties"]["epochs_without_position"] == 1
    fixes = doc["features"][1:]
    assert fixes[0]["geometry"] is None and fixes[0]["properties"]["reason"] == "no_position"
    assert fixes[1]["geometry"]["coordinates"] == pytest.approx([MUSEUM_LON_DEG, MUSEUM_LAT_DEG], abs=1e-4)
    json.dumps(doc, allow_nan=False)  # no NaN anywhere


def test_a_site_without_georeference_is_refused_and_points_to_csv(tmp_path, capsys):
    log = D.write_ilc_log(tmp_path / "w.txt", waypoints=((0, 0, 0), (4, 4, 0), (8, 4, 4)))
    with pytest.raises(NoGeoreferenceError, match="CSV"):
        georef_for(None, io.read(log))
    out = tmp_path / "t.geojson"
    assert main(["locate", "-", str(log), "--strategy", "dr", "--init", "truth", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no georeference" in err and "--out FILE.csv" in err
    assert not out.exists()
