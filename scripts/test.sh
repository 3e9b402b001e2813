#!/usr/bin/env bash
# Runs every check CI runs: formatting, clippy with warnings as errors, the Rust tests, then builds and
# installs the Python package and runs pytest. Safe to run on a fresh machine: it installs what it needs
# from the registries first.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 -m pip install --quiet --upgrade "maturin>=1.5,<2" pip
rustup component add rustfmt clippy >/dev/null 2>&1 || true

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test"
cargo test --workspace --locked
echo "== pip install .[test,compare]"
python3 -m pip install --quiet ".[test,compare]"
echo "== pytest"
python3 -m pytest -q "$@"
