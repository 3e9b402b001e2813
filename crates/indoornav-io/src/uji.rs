//! Fingerprint tables in the UJIIndoorLoc CSV layout, the most common public layout.
//!
//! One header line, then one row per fingerprint, comma-separated: columns `WAP001..WAPnnn` (RSS in dBm,
//! `100` = not detected), then `LONGITUDE`, `LATITUDE` (projected coordinates in metres despite their
//! names), `FLOOR`, `BUILDINGID`, `SPACEID`, `RELATIVEPOSITION`, `USERID`, `PHONEID`, `TIMESTAMP`. Columns
//! are found by name, so their order does not matter; the WAP columns are every column whose name starts
//! with `WAP`. `LONGITUDE`, `LATITUDE`, `FLOOR` and `BUILDINGID` are required, the others default to 0.
//! Errors name the file, the 1-based line and the column.

use std::path::{Path, PathBuf};

use indoornav_core::wifi::RadioPoint;

use crate::error::ReadError;

/// The value UJIIndoorLoc writes for an AP that was not detected.
pub const NOT_DETECTED: f64 = 100.0;

/// Accepted RSS range of a detected AP, dBm.
pub const RSS_RANGE_DBM: (f64, f64) = (-120.0, 0.0);

/// One fingerprint row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UjiRow {
    /// (WAP column index, RSS dBm) of the detected APs, in column order.
    pub rss: Vec<(u32, f64)>,
    /// `LONGITUDE`: east, metres.
    pub x_m: f64,
    /// `LATITUDE`: north, metres.
    pub y_m: f64,
    /// `FLOOR`.
    pub floor: i32,
    /// `BUILDINGID`.
    pub building: i32,
    /// `SPACEID` (0 when absent).
    pub space_id: i64,
    /// `RELATIVEPOSITION` (0 when absent).
    pub relative_position: i64,
    /// `USERID` (0 when absent).
    pub user_id: i64,
    /// `PHONEID` (0 when absent).
    pub phone_id: i64,
    /// `TIMESTAMP`, Unix seconds (0 when absent).
    pub timestamp: i64,
    /// 1-based line number in the file.
    pub line: u64,
}

/// A whole table.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UjiTable {
    /// The file it was read from.
    pub path: PathBuf,
    /// Names of the WAP columns, in column order (`WAP001`, ...).
    pub wap_names: Vec<String>,
    /// The rows in file order.
    pub rows: Vec<UjiRow>,
}

impl UjiTable {
    /// The rows as radio-map points (AP indices are the WAP column indices).
    pub fn radio_points(&self) -> Vec<RadioPoint> {
        self.rows
            .iter()
            .map(|r| RadioPoint { x_m: r.x_m, y_m: r.y_m, floor: r.floor, building: r.building, rss: r.rss.clone() })
            .collect()
    }

    /// The rows as scans against another table's WAP columns (matched by name); WAPs the other table lacks
    /// become [`indoornav_core::wifi::UNKNOWN_AP`].
    pub fn scans_for(&self, wap_names: &[String]) -> Vec<Vec<(u32, f64)>> {
        let mut sorted: Vec<(&str, u32)> = wap_names.iter().enumerate().map(|(i, n)| (n.as_str(), i as u32)).collect();
        sorted.sort_unstable();
        let map: Vec<u32> = self
            .wap_names
            .iter()
            .map(|n| match sorted.binary_search_by(|e| e.0.cmp(n.as_str())) {
                Ok(p) => sorted[p].1,
                Err(_) => indoornav_core::wifi::UNKNOWN_AP,
            })
            .collect();
        self.rows.iter().map(|r| r.rss.iter().map(|&(c, v)| (map[c as usize], v)).collect()).collect()
    }
}

/// Reads a UJIIndoorLoc-layout file.
pub fn read_uji(path: &Path) -> Result<UjiTable, ReadError> {
    let bytes = std::fs::read(path).map_err(|e| ReadError::io(path, &e))?;
    let text = String::from_utf8(bytes).map_err(|e| ReadError::Malformed {
        path: path.to_path_buf(),
        line: 0,
        field: String::new(),
        reason: format!("not UTF-8 text: {e}"),
    })?;
    parse_uji(&text, path)
}

fn unquote(s: &str) -> &str {
    let s = s.trim();
    s.strip_prefix('"').and_then(|t| t.strip_suffix('"')).unwrap_or(s)
}

/// Parses UJIIndoorLoc-layout text; `path` names it in errors.
pub fn parse_uji(text: &str, path: &Path) -> Result<UjiTable, ReadError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((header_idx, header)) = lines.next() else {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    };
    let names: Vec<String> = header.split(',').map(|s| unquote(s).to_string()).collect();
    let col = |name: &str| names.iter().position(|n| n.eq_ignore_ascii_case(name));
    let wap_cols: Vec<usize> = (0..names.len()).filter(|&i| names[i].to_ascii_uppercase().starts_with("WAP")).collect();
    if wap_cols.is_empty() {
        return Err(ReadError::UnknownFormat {
            path: path.to_path_buf(),
            reason: format!("line {}: no WAP columns in the header", header_idx + 1),
        });
    }
    let required = |name: &str| {
        col(name).ok_or_else(|| ReadError::UnknownFormat {
            path: path.to_path_buf(),
            reason: format!("line {}: the header has no `{name}` column", header_idx + 1),
        })
    };
    let (c_lon, c_lat, c_floor, c_bld) =
        (required("LONGITUDE")?, required("LATITUDE")?, required("FLOOR")?, required("BUILDINGID")?);
    let optional = ["SPACEID", "RELATIVEPOSITION", "USERID", "PHONEID", "TIMESTAMP"].map(col);
    let mut seen = std::collections::HashSet::new();
    for &c in &wap_cols {
        if !seen.insert(names[c].to_ascii_uppercase()) {
            return Err(ReadError::Malformed {
                path: path.to_path_buf(),
                line: header_idx as u64 + 1,
                field: names[c].clone(),
                reason: "column name appears twice".into(),
            });
        }
    }
    let mut wap_of_col = vec![u32::MAX; names.len()];
    for (k, &c) in wap_cols.iter().enumerate() {
        wap_of_col[c] = k as u32;
    }
    let mut table = UjiTable {
        path: path.to_path_buf(),
        wap_names: wap_cols.iter().map(|&c| names[c].clone()).collect(),
        rows: Vec::new(),
    };
    let mut fields: Vec<&str> = Vec::with_capacity(names.len());
    for (idx, line) in lines {
        let line_no = idx as u64 + 1;
        fields.clear();
        fields.extend(line.split(','));
        let bad = |field: &str, reason: String| ReadError::Malformed {
            path: path.to_path_buf(),
            line: line_no,
            field: field.to_string(),
            reason,
        };
        if fields.len() != names.len() {
            return Err(bad("", format!("{} fields, the header has {}", fields.len(), names.len())));
        }
        let num = |c: usize| -> Result<f64, ReadError> {
            let s = unquote(fields[c]);
            let v: f64 = s.parse().map_err(|_| bad(&names[c], format!("`{s}` is not a number")))?;
            if !v.is_finite() {
                return Err(bad(&names[c], format!("`{s}` is not finite")));
            }
            Ok(v)
        };
        let int = |c: usize| -> Result<i64, ReadError> {
            let v = num(c)?;
            if v.fract() != 0.0 || v.abs() > 9.0e15 {
                return Err(bad(&names[c], format!("`{}` is not an integer", unquote(fields[c]))));
            }
            Ok(v as i64)
        };
        let mut row = UjiRow { line: line_no, ..UjiRow::default() };
        for &c in &wap_cols {
            let v = num(c)?;
            if v == NOT_DETECTED {
                continue;
            }
            if v < RSS_RANGE_DBM.0 || v > RSS_RANGE_DBM.1 {
                return Err(bad(
                    &names[c],
                    format!(
                        "RSS {v} dBm is outside [{}, {}] dBm (100 means not detected)",
                        RSS_RANGE_DBM.0, RSS_RANGE_DBM.1
                    ),
                ));
            }
            row.rss.push((wap_of_col[c], v));
        }
        row.x_m = num(c_lon)?;
        row.y_m = num(c_lat)?;
        let small = |c: usize| -> Result<i32, ReadError> {
            let v = int(c)?;
            i32::try_from(v).map_err(|_| bad(&names[c], format!("{v} is out of range")))
        };
        row.floor = small(c_floor)?;
        row.building = small(c_bld)?;
        let opt = |c: Option<usize>| -> Result<i64, ReadError> { c.map_or(Ok(0), int) };
        row.space_id = opt(optional[0])?;
        row.relative_position = opt(optional[1])?;
        row.user_id = opt(optional[2])?;
        row.phone_id = opt(optional[3])?;
        row.timestamp = opt(optional[4])?;
        table.rows.push(row);
    }
    if table.rows.is_empty() {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str =
        "WAP001,WAP002,WAP003,LONGITUDE,LATITUDE,FLOOR,BUILDINGID,SPACEID,RELATIVEPOSITION,USERID,PHONEID,TIMESTAMP";

    fn parse(body: &str) -> Result<UjiTable, ReadError> {
        parse_uji(&format!("{HEADER}\n{body}"), Path::new("t.csv"))
    }

    #[test]
    fn reads_rows_with_not_detected_dropped() {
        let t = parse(
            "-50,100,-87,-7637.9,4864903.5,2,1,106,2,11,13,1371713733\r\n100,100,-40,-7500,4864950,0,0,1,1,0,0,0\n",
        )
        .unwrap();
        assert_eq!(t.wap_names, vec!["WAP001", "WAP002", "WAP003"]);
        assert_eq!(t.rows.len(), 2);
        let r = &t.rows[0];
        assert_eq!(r.rss, vec![(0, -50.0), (2, -87.0)]);
        assert_eq!((r.x_m, r.y_m, r.floor, r.building), (-7637.9, 4864903.5, 2, 1));
        assert_eq!((r.space_id, r.relative_position, r.user_id, r.phone_id, r.timestamp), (106, 2, 11, 13, 1371713733));
        assert_eq!(t.rows[1].line, 3);
        let pts = t.radio_points();
        assert_eq!(pts[1].rss, vec![(2, -40.0)]);
    }

    #[test]
    fn errors_name_line_and_field() {
        let e = parse("-50,100,-87,-7637.9,4864903.5,2,1,106,2,11,13,1\n-50,abc,-87,1,2,0,0,0,0,0,0,0\n").unwrap_err();
        assert_eq!(e.line(), Some(3));
        assert!(e.to_string().contains("WAP002") && e.to_string().contains("abc"), "{e}");
        let e = parse("-50,20,-87,1,2,0,0,0,0,0,0,0\n").unwrap_err();
        assert!(e.to_string().contains("WAP002") && e.to_string().contains("outside"), "{e}");
        let e = parse("-50,100,-87,1,2,1.5,0,0,0,0,0,0\n").unwrap_err();
        assert!(e.to_string().contains("FLOOR") && e.to_string().contains("integer"), "{e}");
        let e = parse("-50,100,-87,1,2,0,0\n").unwrap_err();
        assert!(e.to_string().contains(":2:") && e.to_string().contains("fields"), "{e}");
        let e = parse("").unwrap_err();
        assert!(matches!(e, ReadError::Empty { .. }), "{e}");
        let e = parse_uji("A,B\n1,2\n", Path::new("x.csv")).unwrap_err();
        assert!(matches!(e, ReadError::UnknownFormat { .. }), "{e}");
        let e = parse_uji("WAP001,LONGITUDE,LATITUDE,FLOOR\n1,2,3,4\n", Path::new("x.csv")).unwrap_err();
        assert!(e.to_string().contains("BUILDINGID"), "{e}");
        let e = read_uji(Path::new("/nonexistent/uji.csv")).unwrap_err();
        assert!(matches!(e, ReadError::Io { .. }));
    }

    #[test]
    fn optional_columns_and_other_tables_columns() {
        let t = parse_uji(
            "\u{feff}\"LATITUDE\",WAP009,LONGITUDE,FLOOR,BUILDINGID,WAP001\n5,-60,7,1,0,-70\n",
            Path::new("x.csv"),
        )
        .unwrap();
        assert_eq!((t.rows[0].x_m, t.rows[0].y_m, t.rows[0].user_id), (7.0, 5.0, 0));
        let other = vec!["WAP001".to_string(), "WAP002".to_string()];
        assert_eq!(t.scans_for(&other), vec![vec![(indoornav_core::wifi::UNKNOWN_AP, -60.0), (0, -70.0)]]);
    }
}
