//! Getting the bytes of a log (transparently gunzipped), walking its lines, and the strict / lenient
//! policy shared by every reader.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::path::Path;

use flate2::read::MultiGzDecoder;
use indoornav_core::recording::ReadStats;

use crate::error::ReadError;

/// The two magic bytes of a gzip stream.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// True when the bytes start a gzip stream.
pub(crate) fn is_gzip(bytes: &[u8]) -> bool {
    bytes.len() >= 2 && bytes[..2] == GZIP_MAGIC
}

fn gunzip_error(path: &Path, e: std::io::Error) -> ReadError {
    if e.kind() == ErrorKind::UnexpectedEof {
        ReadError::Truncated { path: path.to_path_buf(), line: None, reason: "the gzip stream ends early".into() }
    } else {
        ReadError::UnknownFormat { path: path.to_path_buf(), reason: format!("corrupt gzip data: {e}") }
    }
}

/// Decompresses a gzip stream completely; a cut stream is [`ReadError::Truncated`].
pub(crate) fn gunzip(path: &Path, bytes: &[u8]) -> Result<Vec<u8>, ReadError> {
    let mut out = Vec::with_capacity(bytes.len().saturating_mul(5));
    MultiGzDecoder::new(bytes).read_to_end(&mut out).map_err(|e| gunzip_error(path, e))?;
    Ok(out)
}

/// The whole content of a file, gunzipped when it is a gzip stream.
pub(crate) fn load(path: &Path) -> Result<Vec<u8>, ReadError> {
    let bytes = std::fs::read(path).map_err(|e| ReadError::io(path, &e))?;
    if is_gzip(&bytes) {
        gunzip(path, &bytes)
    } else {
        Ok(bytes)
    }
}

/// At most `limit` bytes from the start of a file (gunzipped), for format sniffing. Never fails on a
/// truncated or corrupt stream: it returns what could be decoded.
pub(crate) fn head(path: &Path, limit: usize) -> Result<Vec<u8>, ReadError> {
    let mut file = File::open(path).map_err(|e| ReadError::io(path, &e))?;
    let mut raw = Vec::with_capacity(limit);
    (&mut file).take(limit as u64).read_to_end(&mut raw).map_err(|e| ReadError::io(path, &e))?;
    if !is_gzip(&raw) {
        return Ok(raw);
    }
    // Re-open and decode only as much as needed.
    let file = File::open(path).map_err(|e| ReadError::io(path, &e))?;
    let mut out = Vec::with_capacity(limit);
    let mut dec = MultiGzDecoder::new(file).take(limit as u64);
    let mut buf = [0u8; 4096];
    loop {
        match dec.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(_) => break,
        }
    }
    Ok(out)
}

/// Why one line could not be used: the field, the reason, and the short category counted in
/// `ReadStats::skipped` in lenient mode.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LineError {
    pub field: String,
    pub reason: String,
    pub kind: &'static str,
}

impl LineError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>, kind: &'static str) -> Self {
        LineError { field: field.into(), reason: reason.into(), kind }
    }

    pub fn missing(field: impl Into<String>) -> Self {
        LineError::new(field, "missing (the line has too few fields)", "missing_field")
    }
}

/// A field's text shortened for an error message.
pub(crate) fn shown(s: &str) -> String {
    if s.chars().count() <= 40 {
        format!("`{s}`")
    } else {
        let cut: String = s.chars().take(40).collect();
        format!("`{cut}...`")
    }
}

/// Parses a finite float.
#[inline]
pub(crate) fn num(s: &str, field: &dyn Fn() -> String) -> Result<f64, LineError> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(LineError::new(field(), format!("{} is not finite", shown(s)), "not_finite")),
        Err(_) => Err(LineError::new(field(), format!("{} is not a number", shown(s)), "not_a_number")),
    }
}

/// Parses an integer.
#[inline]
pub(crate) fn int(s: &str, field: &dyn Fn() -> String) -> Result<i64, LineError> {
    s.trim()
        .parse::<i64>()
        .map_err(|_| LineError::new(field(), format!("{} is not an integer", shown(s)), "not_an_integer"))
}

/// One line of a text file.
pub(crate) struct Line<'a> {
    /// 1-based line number.
    pub no: u64,
    /// The text without its line ending, or why it is not text.
    pub text: Result<&'a str, LineError>,
    /// True for a last line that has no line ending (a sign of a cut-off file).
    pub unterminated: bool,
}

/// The UTF-8 encoding of U+FEFF, the byte-order mark some editors put at the start of a text file.
const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// The bytes without a leading UTF-8 byte-order mark (it would otherwise hide the first line's content).
pub(crate) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(UTF8_BOM).unwrap_or(bytes)
}

/// Calls `f` for every line of `bytes` (split at `\n`, a trailing `\r` removed, a leading byte-order mark
/// ignored). Lines that are not UTF-8 come as errors so the policy decides.
pub(crate) fn for_each_line<'a>(
    bytes: &'a [u8],
    mut f: impl FnMut(Line<'a>) -> Result<(), ReadError>,
) -> Result<u64, ReadError> {
    let bytes = strip_bom(bytes);
    let mut no = 0u64;
    if let Ok(text) = std::str::from_utf8(bytes) {
        // Fast path: one validation for the whole buffer; slicing a str at an ASCII newline is free.
        let mut rest = text;
        while !rest.is_empty() {
            no += 1;
            let (piece, unterminated) = match memchr_newline(rest.as_bytes()) {
                Some(i) => {
                    let l = &rest[..i];
                    rest = &rest[i + 1..];
                    (l, false)
                }
                None => (std::mem::take(&mut rest), true),
            };
            let piece = piece.strip_suffix('\r').unwrap_or(piece);
            f(Line { no, text: Ok(piece), unterminated })?;
        }
        return Ok(no);
    }
    let mut rest = bytes;
    while !rest.is_empty() {
        no += 1;
        let (raw, unterminated) = match memchr_newline(rest) {
            Some(i) => {
                let l = &rest[..i];
                rest = &rest[i + 1..];
                (l, false)
            }
            None => (std::mem::take(&mut rest), true),
        };
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text = std::str::from_utf8(raw).map_err(|_| LineError::new("line", "not valid UTF-8 text", "invalid_utf8"));
        f(Line { no, text, unterminated })?;
    }
    Ok(no)
}

#[inline]
fn memchr_newline(s: &[u8]) -> Option<usize> {
    s.iter().position(|b| *b == b'\n')
}

/// Strict or lenient handling of a bad line.
pub(crate) struct Policy<'a> {
    pub path: &'a Path,
    pub strict: bool,
}

impl Policy<'_> {
    /// Strict: the error. Lenient: counts the line in `stats.skipped` and carries on. A bad last line without
    /// a line ending is reported as a cut-off file.
    pub fn bad_line(&self, stats: &mut ReadStats, line: &Line<'_>, e: LineError) -> Result<(), ReadError> {
        if line.unterminated {
            if self.strict {
                return Err(ReadError::Truncated {
                    path: self.path.to_path_buf(),
                    line: Some(line.no),
                    reason: format!("the last line is cut off ({}: {})", e.field, e.reason),
                });
            }
            *stats.skipped.entry("truncated".to_string()).or_insert(0) += 1;
            return Ok(());
        }
        if self.strict {
            return Err(ReadError::Malformed {
                path: self.path.to_path_buf(),
                line: line.no,
                field: e.field,
                reason: e.reason,
            });
        }
        *stats.skipped.entry(e.kind.to_string()).or_insert(0) += 1;
        Ok(())
    }
}

/// Adds one to a named counter.
#[inline]
pub(crate) fn bump(map: &mut std::collections::BTreeMap<String, u64>, key: &str) {
    if let Some(v) = map.get_mut(key) {
        *v += 1;
    } else {
        map.insert(key.to_string(), 1);
    }
}

/// Counts of record types while a file is read: a short list searched linearly (a log has a dozen types),
/// turned into the `ReadStats` map at the end.
#[derive(Default)]
pub(crate) struct TypeCounter<'a> {
    counts: Vec<(&'a str, u64)>,
}

impl<'a> TypeCounter<'a> {
    #[inline]
    pub fn bump(&mut self, ty: &'a str) {
        match self.counts.iter_mut().find(|(t, _)| *t == ty) {
            Some((_, n)) => *n += 1,
            None => self.counts.push((ty, 1)),
        }
    }

    /// Adds the counts into a stats map.
    pub fn into_map(self, map: &mut std::collections::BTreeMap<String, u64>) {
        for (t, n) in self.counts {
            *map.entry(t.to_string()).or_insert(0) += n;
        }
    }
}

/// Sorts `(time, value)` pairs by time, keeping the file order of equal times.
pub(crate) fn sort_by_time<T, V>(v: &mut [(T, V)])
where
    T: PartialOrd + Copy,
{
    // Logs are nearly sorted, which the stable merge sort handles in close to linear time.
    if v.windows(2).any(|w| w[1].0 < w[0].0) {
        v.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_split_numbered_and_flag_a_missing_final_newline() {
        let mut seen = Vec::new();
        let n = for_each_line(b"a\r\nb\n\nc", |l| {
            seen.push((l.no, l.text.unwrap().to_string(), l.unterminated));
            Ok(())
        })
        .unwrap();
        assert_eq!(n, 4);
        assert_eq!(seen[0], (1, "a".into(), false));
        assert_eq!(seen[2], (3, "".into(), false));
        assert_eq!(seen[3], (4, "c".into(), true));
    }

    #[test]
    fn invalid_utf8_is_an_error_of_that_line_only() {
        let mut bad = Vec::new();
        for_each_line(b"ok\n\xff\xfe\nok\n", |l| {
            if l.text.is_err() {
                bad.push(l.no);
            }
            Ok(())
        })
        .unwrap();
        assert_eq!(bad, vec![2]);
    }

    #[test]
    fn numbers_reject_non_finite_and_garbage() {
        let f = || "x".to_string();
        assert_eq!(num(" 1.5", &f).unwrap(), 1.5);
        assert_eq!(num("NaN", &f).unwrap_err().kind, "not_finite");
        assert_eq!(num("inf", &f).unwrap_err().kind, "not_finite");
        assert_eq!(num("1,5", &f).unwrap_err().kind, "not_a_number");
        assert_eq!(int("12a", &f).unwrap_err().kind, "not_an_integer");
    }

    #[test]
    fn a_cut_gzip_stream_is_truncated() {
        use flate2::{write::GzEncoder, Compression};
        use std::io::Write;
        let mut enc = GzEncoder::new(Vec::new(), Compression::default());
        enc.write_all(&b"ACCE;1;2;3;4;5;3\n".repeat(200)).unwrap();
        let gz = enc.finish().unwrap();
        let p = Path::new("x.gz");
        assert_eq!(gunzip(p, &gz).unwrap().len(), 17 * 200);
        let cut = &gz[..gz.len() / 2];
        assert!(matches!(gunzip(p, cut), Err(ReadError::Truncated { .. })));
    }
}
