#!/usr/bin/env bash
# bench_ffi.sh [REPEATS]
#
# Replay speed through the C interface against the Rust engine, and the size of the stripped library.
# The longest shipped IPIN walk (trial 01 repetition 01, 232 s) against a map of the other three repetitions
# (`python3 -m indoornav survey`, so the package must be installed), for structure 2 and dr:
# examples/c/bench.c (the C interface, as an app calls it) against the same loop in Rust on the engine
# (crates/indoornav-ffi/examples/bench_replay.rs): the fastest CPU time of REPEATS (default 20) replays each,
# over three rounds taken in turn. Linux; release builds into $CARGO_TARGET_DIR (default target/).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
repeats="${1:-20}"
target="${CARGO_TARGET_DIR:-$here/target}"
out="$target/ffi-bench"
mkdir -p "$out"
ipin="data/ipin2023-floor0/01 Logfiles/01 IPIN2023_T3_TrainingTrials (training)"
walk="$ipin/IPIN2023_T3_TrainingTrial01_repetition01.txt.gz"

cargo build --quiet --release --locked -p indoornav-ffi --lib --example bench_replay
lib="$target/release/libindoornav_ffi.so"
gcc -std=c11 -O2 -Wall -Wextra -Werror -Iinclude examples/c/bench.c -L"$target/release" -lindoornav_ffi \
    -Wl,-rpath,"$target/release" -o "$out/bench"
site="$out/site.db"
if ! [ -f "$site" ]; then
    python3 -m indoornav survey "$ipin"/IPIN2023_T3_TrainingTrial01_repetition0{2,3,4}.txt.gz --out "$site" 2>/dev/null
fi

ms() { sed -n "s/.*$1 .*min_ms=\([0-9.]*\).*/\1/p"; }
printf '%-22s %12s %12s %10s %14s\n' strategy "C ABI ms" "Rust ms" "C / Rust" "locate-like ms"
for strategy in dr+wifi+mm@dr+wifi dr; do
    best_c="" best_r="" best_b=""
    for _round in 1 2 3; do
        c=$("$out/bench" "$site" "$walk" "$strategy" "$repeats" | ms c_abi)
        r=$("$target/release/examples/bench_replay" "$site" "$walk" "$strategy" "$repeats")
        rs=$(printf '%s\n' "$r" | ms rust_stream)
        rb=$(printf '%s\n' "$r" | ms rust_run_with_output)
        best_c=$(printf '%s\n%s\n' "$c" "$best_c" | grep . | sort -g | head -1)
        best_r=$(printf '%s\n%s\n' "$rs" "$best_r" | grep . | sort -g | head -1)
        best_b=$(printf '%s\n%s\n' "$rb" "$best_b" | grep . | sort -g | head -1)
    done
    ratio=$(awk -v c="$best_c" -v r="$best_r" 'BEGIN { printf "%.3f", c / r }')
    printf '%-22s %12s %12s %10s %14s\n' "$strategy" "$best_c" "$best_r" "$ratio" "$best_b"
done
"$target/release/examples/bench_replay" "$site" "$walk" dr 5 | grep truth_start_pose | sed 's/^/known start alone: /'
strip --strip-all -o "$out/libindoornav_ffi.stripped.so" "$lib"
printf 'library: %s bytes as built, %s bytes stripped (%s)\n' "$(stat -c %s "$lib")" \
    "$(stat -c %s "$out/libindoornav_ffi.stripped.so")" "$(uname -m)"
