#!/usr/bin/env bash
# The main job on the real sample shipped in data/: installs the package, builds a site map from survey walks,
# positions a held-out walk from nothing with pf and with structure 2, runs every strategy under leave-one-walk-out (Microsoft sample)
# and by repetition folds (IPIN sample), prints the tables (thesis table 5-2 layout) and writes the HTML
# reports. A few minutes on 2 cores. Outputs go to out/demo/ (or $1).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-out/demo}"
. scripts/python_env.sh
# Every pip install below, and the isolated build environment of the package, takes the tested versions.
export PIP_CONSTRAINT="$PWD/requirements/constraints.txt"
if [ -z "${INDOORNAV_DEMO_NO_INSTALL:-}" ]; then  # set it to use the package already installed (maturin develop)
    python3 -m pip install --quiet "maturin>=1.5,<2" pip
    python3 -m pip install --quiet .
fi
# The command through the interpreter it was installed into (a fresh console script may not be on PATH yet).
indoornav() { python3 -m indoornav "$@"; }
mkdir -p "$OUT"

ILC=data/ilc2020-site2-F2/data/site2/F2/path_data_files
mapfile -t LOGS < <(ls "$ILC"/*.txt.gz | sort)
echo "== the sample: $(indoornav info data/ | grep -c '^  format') phone logs (indoornav info data/ lists them); one of them:"
indoornav info "${LOGS[0]}"
HELD_OUT="${LOGS[${#LOGS[@]}-1]}"
unset 'LOGS[${#LOGS[@]}-1]'

echo "== site map from ${#LOGS[@]} survey walks (the last walk is held out)"
indoornav survey "${LOGS[@]}" --out "$OUT/ilc-site.db" --quiet
indoornav map-info "$OUT/ilc-site.db"

echo "== the held-out walk positioned from nothing (the default: pf, the map-aware particle filter, no start given)"
indoornav locate "$OUT/ilc-site.db" "$HELD_OUT" --out "$OUT/held-out-pf.csv"
echo "== ... beside structure 2 (dr+wifi+mm@dr+wifi) handed the known start, and from nothing"
indoornav locate "$OUT/ilc-site.db" "$HELD_OUT" --strategy dr+wifi+mm@dr+wifi --init truth --out "$OUT/held-out-h.geojson"
indoornav locate "$OUT/ilc-site.db" "$HELD_OUT" --strategy dr+wifi+mm@dr+wifi --init none \
    --out "$OUT/held-out-h-no-start.csv"

echo "== every strategy, leave-one-walk-out on the Microsoft sample (a site map per fold from the other walks)"
indoornav evaluate data/ilc2020-site2-F2 --protocol loo --strategies all \
    --json "$OUT/ilc-loo.json" --report "$OUT/ilc-loo" --no-progress

echo "== every strategy, folds by repetition on the IPIN sample (two phones)"
indoornav evaluate data/ipin2023-floor0 --protocol folds --strategies all \
    --json "$OUT/ipin-folds.json" --report "$OUT/ipin-folds" --no-progress

echo
echo "HTML reports: $OUT/ilc-loo/index.html and $OUT/ipin-folds/index.html"
echo "Site map: $OUT/ilc-site.db; held-out walk: $OUT/held-out-pf.csv, $OUT/held-out-h.geojson, $OUT/held-out-h-no-start.csv"
