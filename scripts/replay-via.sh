#!/usr/bin/env bash
# replay-via.sh c|java [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]
#
# Replays LOG through the C interface (examples/c/replay.c) or the Java binding (bindings/java, Replay) and
# prints the trajectory CSV on stdout, row for row as `indoornav locate SITE.db LOG --strategy STRATEGY
# --out FILE.csv [--init none|truth]` writes it (default step model; no start pose by default, as locate;
# the log's known start with `--init truth`). Builds what it needs first: the native library (cargo, profile $INDOORNAV_FFI_PROFILE,
# default release), then the example (gcc; javac and the JNI glue for java) into
# $CARGO_TARGET_DIR/ffi-examples, rebuilding only what changed.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
usage() {
    echo "usage: $0 c|java [--init none|truth] SITE.db|- LOG STRATEGY [CONFIG.toml]" >&2
    exit 2
}
[ $# -ge 1 ] && { [ "$1" = c ] || [ "$1" = java ]; } || usage
via="$1"
shift
init=()
if [ "${1:-}" = --init ]; then
    { [ "${2:-}" = truth ] || [ "${2:-}" = none ]; } || usage
    init=(--init "$2")
    shift 2
fi
{ [ $# -ge 3 ] && [ $# -le 4 ]; } || usage
target="${CARGO_TARGET_DIR:-$here/target}"
profile="${INDOORNAV_FFI_PROFILE:-release}"
case "$profile" in
    dev | test) libdir="$target/debug" ;;
    *) libdir="$target/$profile" ;;
esac
out="$target/ffi-examples"
mkdir -p "$out"

(cd "$here" && cargo build --quiet --locked -p indoornav-ffi --profile "$profile" >&2)
lib="$libdir/libindoornav_ffi.so"
[ -f "$lib" ] || { echo "replay-via: $lib was not built" >&2; exit 2; }

# True when $1 is missing or older than any of the other files.
stale() {
    local t="$1"
    shift
    [ -e "$t" ] || return 0
    local f
    for f in "$@"; do [ "$f" -nt "$t" ] && return 0; done
    return 1
}

CFLAGS=(-std=c11 -O2 -Wall -Wextra -Werror -ffp-contract=off -I"$here/include")
case "$via" in
c)
    exe="$out/replay"
    if stale "$exe" "$here/examples/c/replay.c" "$here/include/indoornav.h" "$lib" "$0"; then
        gcc "${CFLAGS[@]}" "$here/examples/c/replay.c" -L"$libdir" -lindoornav_ffi -Wl,-rpath,"$libdir" -lm -o "$exe"
    fi
    exec "$exe" "${init[@]}" "$@"
    ;;
java)
    javac_path="$(command -v javac)" || { echo "replay-via: javac not found" >&2; exit 2; }
    jdk="${JAVA_HOME:-$(dirname "$(dirname "$(readlink -f "$javac_path")")")}"
    jni="$out/libindoornav_jni.so"
    if stale "$jni" "$here/bindings/java/jni/indoornav_jni.c" "$here/include/indoornav.h" "$lib" "$0"; then
        gcc "${CFLAGS[@]}" -pedantic -fPIC -shared -I"$jdk/include" -I"$jdk/include/linux" \
            "$here/bindings/java/jni/indoornav_jni.c" -L"$libdir" -lindoornav_ffi -Wl,-rpath,"$libdir" -o "$jni"
    fi
    sources=("$here"/bindings/java/src/org/indoornav/*.java "$here/bindings/java/examples/Replay.java")
    if stale "$out/classes/Replay.class" "${sources[@]}" "$0"; then
        rm -rf "$out/classes"
        # Java 8 class files: what Android's D8 takes as they are (and a check that the binding needs no more).
        javac --release 8 -Xlint:all -Werror -d "$out/classes" "${sources[@]}"
    fi
    exec java -Djava.library.path="$out:$libdir" -cp "$out/classes" Replay "${init[@]}" "$@"
    ;;
esac
