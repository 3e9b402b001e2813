//! A writer killed in the middle of writing a site map (SIGKILL: no cleanup code runs) never leaves a
//! half-written map at the target path: either nothing (first write) or the previous map.
//!
//! The test re-runs this test binary as a child process that writes a large map, waits until the child's
//! temporary file exists, kills it, and inspects the target.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use indoornav_core::sitemap::{MagPath, MagRp, SiteMap, SurveyWalk};
use indoornav_io::sitemap_file::{read_site_map, write_site_map, SiteMapError};

const CHILD_ENV: &str = "INDOORNAV_SITEMAP_KILL_CHILD_TARGET";

fn big_map(rps: usize) -> SiteMap {
    SiteMap {
        site: "kill test".into(),
        walks: vec![SurveyWalk { name: "w".into(), ..SurveyWalk::default() }],
        mag_paths: vec![MagPath {
            walk: 0,
            floor: 0,
            rps: (0..rps)
                .map(|i| MagRp {
                    x_m: i as f64 * 0.1,
                    y_m: 1.0,
                    s_m: i as f64 * 0.1,
                    b_ut: 45.0,
                    b_d_ut: 30.0,
                    b_h_ut: 33.0,
                    at_step: i % 7 == 0,
                })
                .collect(),
        }],
        ..SiteMap::default()
    }
}

/// Run only as the child of the test below: writes a large map to the path in the environment.
#[test]
#[ignore = "helper: run as a child process by killed_writer_leaves_no_partial_map"]
fn child_writes_a_large_map() {
    let target = std::env::var(CHILD_ENV).expect("only run as a child process");
    write_site_map(Path::new(&target), &big_map(1_500_000)).unwrap();
}

fn temp_files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "tmp"))
        .collect()
}

/// Starts the child, kills it as soon as its temporary file exists; returns whether it was killed before
/// it could finish.
fn kill_child_mid_write(dir: &Path, target: &Path) -> bool {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .args(["--ignored", "--exact", "child_writes_a_large_map", "--test-threads=1"])
        .env(CHILD_ENV, target)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if !temp_files(dir).is_empty() {
            // Let it write for a moment so the temporary file is partly filled.
            std::thread::sleep(Duration::from_millis(50));
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            return false;
        }
        if start.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let finished_before_kill = matches!(child.try_wait(), Ok(Some(_)));
    let _ = child.kill();
    let _ = child.wait();
    !finished_before_kill
}

#[test]
fn killed_writer_leaves_no_partial_map() {
    let dir = std::env::temp_dir().join(format!("indoornav-sitemap-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let target = dir.join("site.db");

    // First write killed midway: nothing at the target.
    let killed = kill_child_mid_write(&dir, &target);
    if killed {
        assert!(!target.exists(), "a killed first write left a file at the target");
        assert!(matches!(read_site_map(&target), Err(SiteMapError::Io { .. })));
    } else {
        // The child was faster than the kill: then the map must be complete.
        assert_eq!(read_site_map(&target).unwrap().mag_rp_count(), 1_500_000);
        std::fs::remove_file(&target).unwrap();
    }
    for t in temp_files(&dir) {
        std::fs::remove_file(t).unwrap();
    }

    // Overwrite killed midway: the previous map is still there, intact.
    let old = big_map(10);
    write_site_map(&target, &old).unwrap();
    let killed_again = kill_child_mid_write(&dir, &target);
    let now = read_site_map(&target).unwrap();
    if killed_again {
        assert_eq!(now, old, "a killed overwrite damaged the previous map");
    } else {
        assert_eq!(now.mag_rp_count(), 1_500_000);
    }
    eprintln!("killed mid-write: first {killed}, overwrite {killed_again}");
    assert!(killed || killed_again, "the child finished both writes before it could be killed");
    std::fs::remove_dir_all(&dir).unwrap();
}
