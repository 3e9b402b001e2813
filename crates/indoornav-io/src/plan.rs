//! Floor-plan polygons from a site's GeoJSON, into the site frame.
//!
//! The Microsoft Indoor Location Competition floors ship `geojson_map.json` next to `floor_info.json`: a
//! FeatureCollection in WGS84 whose first feature (the one with a `floor` property) is the floor's outline
//! (a MultiPolygon) and whose other features are the shops and rooms on it (Polygons). The competition's
//! plan frame (the frame of the waypoints and of `floor_image.png`) is that outline's bounding box turned
//! into metres: `x = (lon - lon_min) * pi / 180 * a * cos(lat_mid)` and `y = (lat - lat_min) * pi / 180 * a`
//! with `a` = 6378137 m (WGS84's equatorial radius) and `lat_mid` the box's mid latitude. Checked on the
//! shared floors: the box comes out at the `floor_info.json` size to within 0.3 mm, every waypoint lies
//! inside the outline, and 11 of 2,805 lie inside a shop (walkers went in; docs/formats/ilc.md).

use std::path::Path;

use indoornav_core::walkable::{PlanPolygon, PolygonKind};
use serde_json::Value;

use crate::error::ReadError;

/// WGS84 equatorial radius, metres.
const WGS84_A_M: f64 = 6_378_137.0;

fn malformed(path: &Path, field: &str, reason: impl Into<String>) -> ReadError {
    ReadError::Malformed { path: path.to_path_buf(), line: 1, field: field.to_string(), reason: reason.into() }
}

/// The rings of a Polygon or MultiPolygon geometry, as (lon, lat) lists (outer rings only: the holes of
/// shop polygons are not walkable either).
fn rings(geom: &Value) -> Vec<Vec<[f64; 2]>> {
    let ring = |r: &Value| -> Option<Vec<[f64; 2]>> {
        r.as_array()?.iter().map(|p| Some([p.get(0)?.as_f64()?, p.get(1)?.as_f64()?])).collect()
    };
    let coords = geom.get("coordinates");
    match geom.get("type").and_then(Value::as_str) {
        Some("Polygon") => coords.and_then(|c| c.get(0)).and_then(ring).into_iter().collect(),
        Some("MultiPolygon") => coords
            .and_then(Value::as_array)
            .map(|polys| polys.iter().filter_map(|p| p.get(0).and_then(ring)).collect())
            .unwrap_or_default(),
        _ => Vec::new(),
    }
}

/// The polygons of a Microsoft floor's `geojson_map.json` (`text`, read from `path`) in the plan frame
/// (see the module documentation), on `floor`. Errors name the file and what is missing: not JSON, no
/// features, an outline without coordinates.
pub fn ilc_plan_polygons(path: &Path, text: &str, floor: i32) -> Result<Vec<PlanPolygon>, ReadError> {
    let doc: Value = serde_json::from_str(text).map_err(|e| ReadError::Malformed {
        path: path.to_path_buf(),
        line: e.line().max(1) as u64,
        field: "geojson".into(),
        reason: format!("not valid JSON: {e}"),
    })?;
    let features = doc
        .get("features")
        .and_then(Value::as_array)
        .filter(|f| !f.is_empty())
        .ok_or_else(|| malformed(path, "features", "no features"))?;
    // The outline: the feature that names its floor, else the first.
    let outline_at = features.iter().position(|f| f.pointer("/properties/floor").is_some()).unwrap_or(0);
    let outline = rings(features[outline_at].get("geometry").unwrap_or(&Value::Null));
    let pts: Vec<[f64; 2]> =
        outline.iter().flatten().copied().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
    if pts.len() < 3 {
        return Err(malformed(path, "features[outline].geometry", "the floor outline has no coordinates"));
    }
    let (mut lon0, mut lon1, mut lat0, mut lat1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in &pts {
        lon0 = lon0.min(p[0]);
        lon1 = lon1.max(p[0]);
        lat0 = lat0.min(p[1]);
        lat1 = lat1.max(p[1]);
    }
    let m_per_deg_lat = WGS84_A_M * std::f64::consts::PI / 180.0;
    let m_per_deg_lon = m_per_deg_lat * (0.5 * (lat0 + lat1)).to_radians().cos();
    let to_m = |ring: &[[f64; 2]]| -> Vec<[f64; 2]> {
        ring.iter().map(|p| [(p[0] - lon0) * m_per_deg_lon, (p[1] - lat0) * m_per_deg_lat]).collect()
    };
    let mut out: Vec<PlanPolygon> =
        outline.iter().map(|r| PlanPolygon { floor, kind: PolygonKind::Outline, points_m: to_m(r) }).collect();
    for (i, f) in features.iter().enumerate() {
        if i == outline_at {
            continue;
        }
        for r in rings(f.get("geometry").unwrap_or(&Value::Null)) {
            if r.len() >= 3 && r.iter().all(|p| p[0].is_finite() && p[1].is_finite()) {
                out.push(PlanPolygon { floor, kind: PolygonKind::Obstacle, points_m: to_m(&r) });
            }
        }
    }
    Ok(out)
}

/// Reads `geojson_map.json` at `path` ([`ilc_plan_polygons`]).
pub fn read_ilc_plan_polygons(path: &Path, floor: i32) -> Result<Vec<PlanPolygon>, ReadError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| ReadError::Io { path: path.to_path_buf(), reason: e.to_string() })?;
    ilc_plan_polygons(path, &text, floor)
}

/// The plan polygons that come with a recording's floor, when its dataset has them: for a Microsoft log,
/// `geojson_map.json` in the floor folder (beside `floor_info.json`, one level above the log's folder, or in
/// it), on the floor of the log's truth points (else its header's floor name). `Ok(None)` when there is
/// none; errors for one that does not read.
pub fn plan_polygons_for(rec: &indoornav_core::Recording) -> Result<Option<Vec<PlanPolygon>>, ReadError> {
    if rec.meta.source_format != indoornav_core::recording::SourceFormat::Ilc2020 {
        return Ok(None);
    }
    let log = Path::new(&rec.meta.path);
    let Some(parent) = log.parent() else { return Ok(None) };
    let floor = rec.truth.first().map(|p| p.floor).or_else(|| crate::ilc::floor_number(&rec.meta.floor)).unwrap_or(0);
    for dir in [parent.parent(), Some(parent)].into_iter().flatten() {
        let f = dir.join("geojson_map.json");
        if f.is_file() {
            return read_ilc_plan_polygons(&f, floor).map(Some);
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outline_box_becomes_the_plan_frame_and_shops_are_obstacles() {
        // A 0.001 deg box around 30 N with one shop in its middle.
        let text = r#"{"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"floor": "F1"}, "geometry": {"type": "MultiPolygon",
             "coordinates": [[[[120.0, 30.0], [120.001, 30.0], [120.001, 30.001], [120.0, 30.001], [120.0, 30.0]]]]}},
            {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon",
             "coordinates": [[[120.0004, 30.0004], [120.0006, 30.0004], [120.0006, 30.0006], [120.0004, 30.0006]]]}},
            {"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [120.0, 30.0]}}
        ]}"#;
        let polys = ilc_plan_polygons(Path::new("g.json"), text, 0).unwrap();
        assert_eq!(polys.len(), 2);
        assert_eq!((polys[0].kind, polys[1].kind), (PolygonKind::Outline, PolygonKind::Obstacle));
        let xs: Vec<f64> = polys[0].points_m.iter().map(|p| p[0]).collect();
        let width = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        // 0.001 deg of longitude at 30.0005 N: 96.5 m; of latitude 111.3 m.
        assert!(
            (width - 0.001 * WGS84_A_M * std::f64::consts::PI / 180.0 * 30.0005f64.to_radians().cos()).abs() < 1e-6
        );
        assert!((polys[0].points_m[2][1] - 111.319).abs() < 0.01, "{:?}", polys[0].points_m);
        assert!(polys[1].points_m.iter().all(|p| p[0] > 38.0 && p[0] < 58.0));
    }

    #[test]
    fn broken_files_name_the_field() {
        let e = ilc_plan_polygons(Path::new("g.json"), "{", 0).unwrap_err();
        assert!(e.to_string().contains("g.json") && e.to_string().contains("not valid JSON"), "{e}");
        let e = ilc_plan_polygons(Path::new("g.json"), r#"{"features": []}"#, 0).unwrap_err();
        assert!(e.to_string().contains("features"), "{e}");
        let e = ilc_plan_polygons(Path::new("g.json"), r#"{"features": [{"geometry": {"type": "Point"}}]}"#, 0);
        assert!(e.unwrap_err().to_string().contains("outline"));
    }
}
