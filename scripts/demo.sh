#!/usr/bin/env bash
# The main job on the real sample shipped in data/: installs the package, then runs it.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --upgrade "maturin>=1.5,<2" pip
python3 -m pip install --quiet .
indoornav info data/
