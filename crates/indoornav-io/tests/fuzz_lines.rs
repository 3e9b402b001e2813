//! Property tests: random and mutated lines never make a reader panic, and every error about a line names
//! that line. The real lines come from the sample shipped in `data/` (always present).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use indoornav_io::{read_bytes, ReadError, ReadOptions};
use proptest::prelude::*;

fn sample(rel: &str) -> Vec<String> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(rel);
    let raw = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut text = String::new();
    flate2::read::GzDecoder::new(&raw[..]).read_to_string(&mut text).unwrap();
    text.lines().map(str::to_string).collect()
}

/// The header, 300 data lines and the trailer of a shipped ILC walk.
fn ilc_lines() -> Vec<String> {
    static LINES: OnceLock<Vec<String>> = OnceLock::new();
    LINES
        .get_or_init(|| {
            let all = sample("ilc2020-site2-F2/data/site2/F2/path_data_files/5dd3792c44333f00067aa1c3.txt.gz");
            let mut v: Vec<String> = all.iter().take(310).cloned().collect();
            v.push(all.last().unwrap().clone());
            v
        })
        .clone()
}

/// The header and 300 data lines of a shipped IPIN log.
fn ipin_lines() -> Vec<String> {
    static LINES: OnceLock<Vec<String>> = OnceLock::new();
    LINES
        .get_or_init(|| {
            sample("ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)/IPIN2023_T3_TrainingTrial01_repetition03.txt.gz")
                .into_iter()
                .take(340)
                .collect()
        })
        .clone()
}

fn nowhere() -> PathBuf {
    PathBuf::from("/nonexistent/indoornav-fuzz/path_data_files/log.txt")
}

fn opts(strict: bool) -> ReadOptions {
    let mut o = ReadOptions { strict, ..ReadOptions::default() };
    o.reader.use_ipin_cal_origin = false;
    o
}

#[derive(Clone, Debug)]
enum Mutation {
    Replace(usize, char),
    Delete(usize),
    Insert(usize, char),
    Cut(usize),
    Field(usize, String),
}

fn apply(line: &str, m: &Mutation) -> String {
    let chars: Vec<char> = line.chars().collect();
    let at = |i: usize| if chars.is_empty() { 0 } else { i % (chars.len() + 1) };
    let mut out = chars.clone();
    match m {
        Mutation::Replace(i, c) if !chars.is_empty() => out[i % chars.len()] = *c,
        Mutation::Replace(..) => {}
        Mutation::Delete(i) if !chars.is_empty() => {
            out.remove(i % chars.len());
        }
        Mutation::Delete(_) => {}
        Mutation::Insert(i, c) => out.insert(at(*i), *c),
        Mutation::Cut(i) => out.truncate(at(*i)),
        Mutation::Field(i, s) => {
            let sep = if line.contains('\t') { '\t' } else { ';' };
            let mut fields: Vec<String> = line.split(sep).map(str::to_string).collect();
            let k = i % fields.len();
            fields[k] = s.clone();
            return fields.join(&sep.to_string());
        }
    }
    out.into_iter().collect()
}

fn any_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(vec!['\t', ';', ',', '.', '-', 'e', 'E', '0', '9', ' ', '#', '%', 'N', 'x', '\u{fffd}']),
        any::<char>().prop_filter("no line breaks", |c| *c != '\n' && *c != '\r'),
    ]
}

fn field_text() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-1e309".to_string()),
        Just("".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("1e300".to_string()),
        "[ -~]{0,12}".prop_map(|s| s.replace(['\t', ';'], " ")),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any_char()).prop_map(|(i, c)| Mutation::Replace(i, c)),
        any::<usize>().prop_map(Mutation::Delete),
        (any::<usize>(), any_char()).prop_map(|(i, c)| Mutation::Insert(i, c)),
        any::<usize>().prop_map(Mutation::Cut),
        (any::<usize>(), field_text()).prop_map(|(i, s)| Mutation::Field(i, s)),
    ]
}

/// Reads `lines` with line `k` (0-based) mutated; an error must be about exactly that line (1-based k + 1).
fn check_mutated(lines: &[String], k: usize, m: &Mutation) -> Result<(), TestCaseError> {
    let mut v = lines.to_vec();
    v[k] = apply(&v[k], m);
    let text = v.join("\n") + "\n";
    for strict in [true, false] {
        match read_bytes(&nowhere(), text.as_bytes(), &opts(strict)) {
            Ok(r) => prop_assert!(r.validate().is_ok()),
            Err(ReadError::Malformed { line, .. }) => {
                prop_assert!(strict, "lenient mode failed on a line: {}", line);
                prop_assert_eq!(line, k as u64 + 1, "mutated line {:?}", v[k]);
            }
            Err(e) => prop_assert!(false, "mutating line {} ({:?}) gave {e}", k + 1, v[k]),
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 384, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_ilc_lines_fail_on_their_own_line(k in 0usize..310, m in mutation()) {
        let lines = ilc_lines();
        check_mutated(&lines, k.min(lines.len() - 2), &m)?;
    }

    #[test]
    fn mutated_ipin_lines_fail_on_their_own_line(k in 0usize..340, m in mutation()) {
        let lines = ipin_lines();
        check_mutated(&lines, k.min(lines.len() - 1), &m)?;
    }

    #[test]
    fn random_lines_inside_a_log_fail_on_their_own_line(
        which in 0usize..2,
        k in 12usize..300,
        junk in "[^\r\n]{0,80}",
    ) {
        let mut lines = if which == 0 { ilc_lines() } else { ipin_lines() };
        let k = k.min(lines.len() - 2);
        lines.insert(k, junk);
        let text = lines.join("\n") + "\n";
        match read_bytes(&nowhere(), text.as_bytes(), &opts(true)) {
            Ok(_) => {}
            Err(ReadError::Malformed { line, .. }) => prop_assert_eq!(line, k as u64 + 1),
            Err(e) => prop_assert!(false, "{e}"),
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000), strict in any::<bool>()) {
        let n_lines = bytes.split(|b| *b == b'\n').count() as u64;
        if let Err(e) = read_bytes(&nowhere(), &bytes, &opts(strict)) {
            if let Some(line) = e.line() {
                prop_assert!(line >= 1 && line <= n_lines, "{e}");
            }
            prop_assert!(!e.to_string().is_empty());
        }
    }

    #[test]
    fn random_text_in_log_shape_never_panics(
        head in prop::sample::select(vec!["#\tstartTime:1574135867970\n", "% GetSensorData\n", ""]),
        body in prop::collection::vec("[0-9A-Z_;\t.eE+-]{0,40}", 0..40),
        strict in any::<bool>(),
    ) {
        let text = format!("{head}{}", body.join("\n"));
        let n_lines = text.split('\n').count() as u64;
        if let Err(e) = read_bytes(&nowhere(), text.as_bytes(), &opts(strict)) {
            if let Some(line) = e.line() {
                prop_assert!(line >= 1 && line <= n_lines, "{e}");
            }
        }
    }
}

#[test]
fn the_unmutated_bases_read_cleanly() {
    for lines in [ilc_lines(), ipin_lines()] {
        let text = lines.join("\n") + "\n";
        let r = read_bytes(&nowhere(), text.as_bytes(), &opts(true)).unwrap();
        assert!(r.accel_mps2.len() > 20 && r.stats.skipped.is_empty());
    }
}

/// Found by the property test above: the decimal point deleted from the first ACCE record's sensor
/// timestamp (5050.9480 -> 50509480) put that stream's time origin far ahead, and the error named the next
/// ACCE record (time going back) instead of the one that was wrong.
#[test]
fn a_wrong_first_sensor_timestamp_is_blamed_on_its_own_line() {
    let lines = ipin_lines();
    assert!(lines[39].starts_with("ACCE;0.0890;5050.9480;"), "{}", lines[39]);
    check_mutated(&lines, 39, &Mutation::Delete(16)).unwrap();
}
