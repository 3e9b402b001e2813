#!/usr/bin/env bash
# Writes include/indoornav.h from crates/indoornav-ffi with cbindgen (the pinned version below).
# `--check` writes nothing and fails when the checked-in header differs from what the code gives (CI).
# cbindgen is taken from PATH when it is the pinned version, else installed once into
# ${CBINDGEN_ROOT:-~/.cache/indoornav/cbindgen} (a debug build: about 1.5 min on 2 cores, then cached).
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=0.29.4
ROOT="${CBINDGEN_ROOT:-$HOME/.cache/indoornav/cbindgen}"
want="cbindgen $VERSION"
if command -v cbindgen >/dev/null 2>&1 && [ "$(cbindgen --version)" = "$want" ]; then
    CBINDGEN=cbindgen
else
    CBINDGEN="$ROOT/bin/cbindgen"
    if ! [ -x "$CBINDGEN" ] || [ "$("$CBINDGEN" --version)" != "$want" ]; then
        echo "installing $want into $ROOT (once)" >&2
        cargo install --quiet --locked --debug --root "$ROOT" "cbindgen@$VERSION"
    fi
fi
out=include/indoornav.h
tmp="$(mktemp)"
trap 'rm -f "$tmp"' EXIT
"$CBINDGEN" --quiet --config crates/indoornav-ffi/cbindgen.toml --crate indoornav-ffi --output "$tmp" crates/indoornav-ffi
if [ "${1:-}" = "--check" ]; then
    if ! diff -u "$out" "$tmp"; then
        echo "include/indoornav.h is out of date: run scripts/gen_header.sh and commit the result" >&2
        exit 1
    fi
    echo "include/indoornav.h is current"
else
    cp "$tmp" "$out"
    echo "wrote $out"
fi
