//! Which format a file is in (from its content, never its name), and finding the logs in a directory.

use std::path::{Path, PathBuf};

use indoornav_core::recording::SourceFormat;

use crate::canonical;
use crate::error::ReadError;
use crate::source;

/// How many bytes of a file are looked at to tell its format.
const SNIFF_BYTES: usize = 16 * 1024;

/// True for an ILC data line: `<unix ms>\tTYPE_...`.
fn looks_ilc(line: &str) -> bool {
    let mut it = line.split('\t');
    let t = it.next().unwrap_or("");
    let ty = it.next().unwrap_or("");
    !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) && ty.starts_with("TYPE_")
}

/// True for an IPIN / GetSensorData data line: a four-character upper-case record type then `;`.
fn looks_ipin(line: &str) -> bool {
    let b = line.as_bytes();
    b.len() > 5 && b[4] == b';' && b[..4].iter().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
}

/// The format of a log from the start of its text, `None` when it is none we read. A file of header lines
/// alone counts (it is then an empty log).
pub(crate) fn sniff_text(head: &[u8]) -> Option<SourceFormat> {
    sniff(head).map(|(f, _)| f)
}

/// The format and whether the evidence is firm (a data line or a signature header line) rather than only
/// comment lines in the format's style.
fn sniff(head: &[u8]) -> Option<(SourceFormat, bool)> {
    let text = String::from_utf8_lossy(source::strip_bom(head));
    let mut hint = None;
    let mut strangers = 0;
    for line in text.lines().take(200) {
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        if line.starts_with('#') {
            if line.contains("startTime:") || line.contains("SiteID:") {
                return Some((SourceFormat::Ilc2020, true));
            }
            if line.starts_with("#\t") {
                hint = hint.or(Some((SourceFormat::Ilc2020, false)));
            }
            continue;
        }
        if line.starts_with('%') {
            if line.contains("GetSensorData") {
                return Some((SourceFormat::Ipin, true));
            }
            hint = hint.or(Some((SourceFormat::Ipin, false)));
            continue;
        }
        if looks_ilc(line) {
            return Some((SourceFormat::Ilc2020, true));
        }
        if looks_ipin(line) {
            return Some((SourceFormat::Ipin, true));
        }
        // A line of neither shape: a log may have a damaged line, so look further, but not for long.
        strangers += 1;
        if strangers >= MAX_STRANGE_LINES {
            return None;
        }
    }
    hint
}

/// How many lines of neither format's shape the sniffer passes over before it gives up.
const MAX_STRANGE_LINES: usize = 3;

/// The format of the file or directory at `path`, from its content.
pub fn detect_format(path: &Path) -> Result<SourceFormat, ReadError> {
    let meta = std::fs::metadata(path).map_err(|e| ReadError::io(path, &e))?;
    if meta.is_dir() {
        return if canonical::is_canonical_dir(path) {
            Ok(SourceFormat::Canonical)
        } else {
            Err(ReadError::UnknownFormat {
                path: path.to_path_buf(),
                reason: format!(
                    "a directory without {} is not a recording (list the logs in it with list_logs / read_many)",
                    canonical::META_FILE
                ),
            })
        };
    }
    if path.file_name().is_some_and(|n| n == canonical::META_FILE) {
        return Ok(SourceFormat::Canonical);
    }
    let head = source::head(path, SNIFF_BYTES)?;
    if source::strip_bom(&head).iter().all(|b| b.is_ascii_whitespace()) {
        return Err(ReadError::Empty { path: path.to_path_buf() });
    }
    sniff_text(&head).ok_or_else(|| ReadError::UnknownFormat {
        path: path.to_path_buf(),
        reason: "neither a Microsoft ILC 2.0 path file (`<unix ms>\\tTYPE_...` lines), an IPIN / GetSensorData \
                 logfile (`ACCE;...` lines) nor a canonical directory"
            .into(),
    })
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), ReadError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ReadError::io(dir, &e))?;
    let mut children: Vec<PathBuf> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| ReadError::io(dir, &e))?;
        if entry.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        children.push(entry.path());
    }
    children.sort();
    for p in children {
        // Symlinked directories are not followed (no loops); symlinked files are.
        let Ok(link_meta) = std::fs::symlink_metadata(&p) else { continue };
        let is_link = link_meta.file_type().is_symlink();
        let Ok(meta) = std::fs::metadata(&p) else { continue };
        if meta.is_dir() {
            if is_link {
                continue;
            }
            if canonical::is_canonical_dir(&p) {
                out.push(p);
            } else {
                walk(&p, out)?;
            }
        } else if meta.is_file() {
            if let Ok(head) = source::head(&p, SNIFF_BYTES) {
                if matches!(sniff(&head), Some((SourceFormat::Ilc2020 | SourceFormat::Ipin, true))) {
                    out.push(p);
                }
            }
        }
    }
    Ok(())
}

/// The logs at `path`: a file is itself; a canonical directory is itself; any other directory is searched
/// recursively for files whose content is an ILC or IPIN log and for canonical directories, sorted by path.
/// A directory with none is [`ReadError::NoLogs`].
pub fn list_logs(path: &Path) -> Result<Vec<PathBuf>, ReadError> {
    let meta = std::fs::metadata(path).map_err(|e| ReadError::io(path, &e))?;
    if !meta.is_dir() || canonical::is_canonical_dir(path) {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut out = Vec::new();
    walk(path, &mut out)?;
    if out.is_empty() {
        return Err(ReadError::NoLogs { path: path.to_path_buf() });
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_are_told_apart_by_content() {
        assert_eq!(sniff_text(b"#\tstartTime:1\n1\tTYPE_WIFI\ta\n"), Some(SourceFormat::Ilc2020));
        assert_eq!(sniff_text(b"1574135867974\tTYPE_DIST1\t1\t2\t3\n"), Some(SourceFormat::Ilc2020));
        assert_eq!(sniff_text(b"% LogFile created by the 'GetSensorData' App\n"), Some(SourceFormat::Ipin));
        assert_eq!(sniff_text(b"\nACCE;0.1;2.0;1;2;3;3\n"), Some(SourceFormat::Ipin));
        assert_eq!(sniff_text(b"pointID,Lat,Lon\n9001,49.4,11.1\n9002,49.4,11.1\n"), None);
        assert_eq!(sniff_text(b"\tstartTime:1\n#\tSiteID:x\n"), Some(SourceFormat::Ilc2020));
        assert_eq!(sniff_text(b"\x89PNG\r\n\x1a\n"), None);
        assert_eq!(sniff_text(b"# A markdown title\n\nSome text.\n"), None);
        assert_eq!(sniff(b"% a comment only\n"), Some((SourceFormat::Ipin, false)));
        // A byte-order mark does not hide the signature header line.
        assert_eq!(sniff(b"\xef\xbb\xbf#\tstartTime:1\n"), Some((SourceFormat::Ilc2020, true)));
        assert_eq!(sniff(b"\xef\xbb\xbf% LogFile created by GetSensorData\r\n"), Some((SourceFormat::Ipin, true)));
    }
}
