#!/usr/bin/env bash
# bench_ffi.sh [ROUNDS]
#
# Replay speed through the C interface against the Rust engine, and the size of the stripped library.
# The longest shipped IPIN walk (trial 01 repetition 01, 232 s) against a map of the other three repetitions
# (`python3 -m indoornav survey`, so the package must be installed), for structure 2, dr and pf:
# examples/c/bench.c (the C interface, as an app calls it) against the same loop in Rust on the engine
# (crates/indoornav-ffi/examples/bench_replay.rs), both with the known start computed in the timing (as
# fusion::run_with_output, what indoornav locate runs) and the stream alone: the fastest CPU time of one
# replay over ROUNDS (default 10) rounds of 5 replays each, the two sides taken in turn so that the load of
# a shared machine falls on both alike. Linux; release builds into $CARGO_TARGET_DIR (default target/).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
rounds="${1:-10}"
repeats=5
target="${CARGO_TARGET_DIR:-$here/target}"
out="$target/ffi-bench"
mkdir -p "$out"
ipin="data/ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"
walk="$ipin/IPIN2023_T3_TrainingTrial01_repetition01.txt.gz"

cargo build --quiet --release --locked -p indoornav-ffi --lib --example bench_replay
lib="$target/release/libindoornav_ffi.so"
gcc -std=c11 -O2 -Wall -Wextra -Werror -Iinclude examples/c/bench.c -L"$target/release" -lindoornav_ffi \
    -Wl,-rpath,"$target/release" -o "$out/bench"
# Surveyed on each run (well under a second), so the map is always the current survey's.
site="$out/site.db"
python3 -m indoornav survey "$ipin"/IPIN2023_T3_TrainingTrial01_repetition0{2,3,4}.txt.gz --out "$site" >/dev/null 2>&1

ms() { sed -n "s/^$1 .*min_ms=\([0-9.]*\).*/\1/p"; }
lowest() { printf '%s\n' "$@" | grep . | sort -g | head -1; }
printf '%-20s %26s %26s\n' "" "with the known start" "the stream alone"
printf '%-20s %9s %9s %6s %9s %9s %6s\n' strategy "C ABI" "Rust" "ratio" "C ABI" "Rust" "ratio"
for strategy in dr+wifi+mm@dr+wifi dr pf; do
    ct="" cs="" rt="" rs=""
    for _round in $(seq "$rounds"); do
        c=$("$out/bench" "$site" "$walk" "$strategy" "$repeats")
        r=$("$target/release/examples/bench_replay" "$site" "$walk" "$strategy" "$repeats")
        ct=$(lowest "$ct" "$(printf '%s\n' "$c" | ms c_abi)")
        cs=$(lowest "$cs" "$(printf '%s\n' "$c" | ms c_abi_stream)")
        rt=$(lowest "$rt" "$(printf '%s\n' "$r" | ms rust_run_with_output)")
        rs=$(lowest "$rs" "$(printf '%s\n' "$r" | ms rust_stream)")
    done
    ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", a / b }'; }
    printf '%-20s %9s %9s %6s %9s %9s %6s\n' "$strategy" "$ct" "$rt" "$(ratio "$ct" "$rt")" "$cs" "$rs" "$(ratio "$cs" "$rs")"
done
echo "(ms: fastest CPU time of one replay; Rust with the known start = fusion::run_with_output)"
"$target/release/examples/bench_replay" "$site" "$walk" dr 5 | grep truth_start_pose | sed 's/^/known start alone: /'
strip --strip-all -o "$out/libindoornav_ffi.stripped.so" "$lib"
printf 'library: %s bytes as built, %s bytes stripped (%s)\n' "$(stat -c %s "$lib")" \
    "$(stat -c %s "$out/libindoornav_ffi.stripped.so")" "$(uname -m)"
