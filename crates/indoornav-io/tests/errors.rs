//! Every kind of bad input is its own clear error: empty, truncated (mid-line or a cut gzip stream), the
//! wrong format, a directory without logs, a missing file.

use std::io::Write;
use std::path::{Path, PathBuf};

use flate2::{write::GzEncoder, Compression};
use indoornav_io::{list_logs, read_recording, ReadError, ReadOptions, SourceFormat};

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("indoornav-io-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
    fn file(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const IPIN: &str = "% LogFile created by the 'GetSensorData' App for Android.\n\
ACCE;0.10;100.00;0.1;0.2;9.8;3\n\
ACCE;0.12;100.02;0.1;0.2;9.8;3\n\
WIFI;0.50;100.4;net;aa:bb:00:00:00:01;2437;-60\n\
POSI;1.0;1;49.46;11.11;0;100\n";

fn gz(bytes: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn read(p: &Path) -> Result<indoornav_core::Recording, ReadError> {
    read_recording(p, &ReadOptions::default())
}

#[test]
fn empty_and_header_only_files_are_empty() {
    let d = TempDir::new("empty");
    assert!(matches!(read(&d.file("a.txt", b"")), Err(ReadError::Empty { .. })));
    assert!(matches!(read(&d.file("b.txt", b"\n \n")), Err(ReadError::Empty { .. })));
    assert!(matches!(read(&d.file("c.txt", b"% GetSensorData header only\n")), Err(ReadError::Empty { .. })));
    assert!(matches!(read(&d.file("d.txt.gz", &gz(b""))), Err(ReadError::Empty { .. })));
}

#[test]
fn a_cut_last_line_and_a_cut_gzip_stream_are_truncated() {
    let d = TempDir::new("cut");
    let cut = &IPIN[..IPIN.len() - 12];
    match read(&d.file("a.txt", cut.as_bytes())) {
        Err(ReadError::Truncated { line: Some(5), .. }) => {}
        other => panic!("{other:?}"),
    }
    let z = gz(IPIN.repeat(50).as_bytes());
    match read(&d.file("b.txt.gz", &z[..z.len() - 10])) {
        Err(ReadError::Truncated { .. }) => {}
        other => panic!("{other:?}"),
    }
    // The whole stream reads, gzip or not, with the same content.
    let plain = read(&d.file("c.txt", IPIN.as_bytes())).unwrap();
    let zipped = read(&d.file("d.txt.gz", &gz(IPIN.as_bytes()))).unwrap();
    assert_eq!(plain.accel_mps2, zipped.accel_mps2);
    assert_eq!(plain.truth, zipped.truth);
}

#[test]
fn wrong_formats_are_named() {
    let d = TempDir::new("fmt");
    let csv = d.file("refs.csv", b"pointID,Lat,Lon\n9001,49.46,11.11\n");
    assert!(matches!(read(&csv), Err(ReadError::UnknownFormat { .. })));
    let png = d.file("x.png", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR");
    assert!(matches!(read(&png), Err(ReadError::UnknownFormat { .. })));
    let ipin = d.file("log.txt", IPIN.as_bytes());
    let opts = ReadOptions { format: Some(SourceFormat::Ilc2020), ..ReadOptions::default() };
    match read_recording(&ipin, &opts) {
        Err(ReadError::UnknownFormat { reason, .. }) => assert!(reason.contains("ipin"), "{reason}"),
        other => panic!("{other:?}"),
    }
    // A plain directory is not a recording (it holds logs: list them).
    match read(&d.0) {
        Err(ReadError::UnknownFormat { reason, .. }) => assert!(reason.contains("list_logs"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn directories_list_their_logs_by_content_or_say_there_are_none() {
    let d = TempDir::new("dir");
    std::fs::create_dir_all(d.0.join("sub/deeper")).unwrap();
    d.file("notes.md", b"# not a log\n");
    d.file("sub/deeper/walk.bin", &gz(IPIN.as_bytes()));
    d.file("sub/a.txt", IPIN.as_bytes());
    d.file("sub/refs.csv", b"a,b\n1,2\n");
    let logs = list_logs(&d.0).unwrap();
    let names: Vec<String> = logs.iter().map(|p| p.strip_prefix(&d.0).unwrap().display().to_string()).collect();
    assert_eq!(names, vec!["sub/a.txt", "sub/deeper/walk.bin"]);
    let empty = TempDir::new("nologs");
    empty.file("readme.txt", b"hello\n");
    assert!(matches!(list_logs(&empty.0), Err(ReadError::NoLogs { .. })));
    assert!(matches!(list_logs(&empty.0.join("missing")), Err(ReadError::Io { .. })));
    assert!(matches!(read(&empty.0.join("missing.txt")), Err(ReadError::Io { .. })));
}

#[test]
fn lenient_mode_counts_what_strict_mode_stops_at() {
    let d = TempDir::new("lenient");
    let bad = IPIN.replace("ACCE;0.12;100.02;0.1", "ACCE;0.12;100.02;abc") + "GYRO;0.2;100.1;1;2\n";
    let p = d.file("a.txt", bad.as_bytes());
    match read(&p) {
        Err(e @ ReadError::Malformed { .. }) => {
            assert_eq!(e.line(), Some(3));
            assert_eq!(e.field(), Some("ACCE.x"));
            assert_eq!(e.to_string(), format!("{}:3: ACCE.x: `abc` is not a number", p.display()));
        }
        other => panic!("{other:?}"),
    }
    let r = read_recording(&p, &ReadOptions { strict: false, ..ReadOptions::default() }).unwrap();
    assert_eq!(r.accel_mps2.len(), 1);
    assert_eq!(r.stats.skipped.get("not_a_number"), Some(&1));
    assert_eq!(r.stats.skipped.get("missing_field"), Some(&1));
}
