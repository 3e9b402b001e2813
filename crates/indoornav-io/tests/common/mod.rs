//! What the real-data tests share: where `../shared/data` is.

use std::path::{Path, PathBuf};

/// The shared real recordings: `$INDOORNAV_SHARED_DATA`, else `shared/data` beside the workspace (or one
/// level up, for a worktree under `wt/NAME`). `None`, with a message, when absent: the test then checks
/// nothing, which is right on a machine without the data, and wrong in CI: with
/// `INDOORNAV_REQUIRE_SHARED_DATA=1` (set by `.ci/run`) a missing folder fails the test instead.
pub fn shared_data() -> Option<PathBuf> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let candidates = match std::env::var_os("INDOORNAV_SHARED_DATA") {
        Some(d) => vec![PathBuf::from(d)],
        None => vec![manifest.join("../../../shared/data"), manifest.join("../../../../shared/data")],
    };
    let found = candidates.iter().find(|d| d.is_dir()).cloned();
    if found.is_none() {
        let required = std::env::var("INDOORNAV_REQUIRE_SHARED_DATA").is_ok_and(|v| v == "1");
        assert!(!required, "shared real data not found at {candidates:?} and INDOORNAV_REQUIRE_SHARED_DATA=1");
        eprintln!("skipping: shared real data not found at {candidates:?} (set INDOORNAV_SHARED_DATA)");
    }
    found
}
