#!/usr/bin/env bash
# Runs every check CI runs: formatting, clippy with warnings as errors, the Rust tests, the C header against
# the code, then builds and installs the Python package and runs pytest (which also builds and runs the C and
# Java embedding examples: tests/test_embedding.py, with gcc and a JDK). Safe to run on a fresh machine: it
# installs what it needs from the registries first.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/python_env.sh
# Every pip install below, and the isolated build environment of the package, takes the tested versions.
export PIP_CONSTRAINT="$PWD/requirements/constraints.txt"

python3 -m pip install --quiet "maturin>=1.5,<2" pip
rustup component add rustfmt clippy >/dev/null 2>&1 || true
# The report test opens the HTML report in a real headless browser; install Debian's chromium when missing
# (the test skips with a message when no browser can be had).
if command -v apt-get >/dev/null 2>&1 && ! command -v chromium >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1 && SUDO="sudo -n"
    APT="$SUDO env DEBIAN_FRONTEND=noninteractive apt-get -y -qq"
    { $APT install --no-install-recommends chromium >/dev/null 2>&1 \
        || { $APT update >/dev/null 2>&1 && $APT install --no-install-recommends chromium >/dev/null 2>&1; }; } \
        || echo "note: could not install chromium; the browser check of the report will be skipped"
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test"
cargo test --workspace --locked
# The C header must be what cbindgen makes of crates/indoornav-ffi (installs the pinned cbindgen once).
echo "== include/indoornav.h"
scripts/gen_header.sh --check
echo "== pip install .[test,compare]"
python3 -m pip install --quiet ".[test,compare]"
echo "== pytest"
python3 -m pytest -q "$@"
