#!/usr/bin/env bash
# `mrio demo` end to end (the README's main command, without plots): every estimator gets a row in
# the paper's table, and compare.csv holds one successful run per estimator.
# usage: test_demo.sh MRIO_BINARY
set -euo pipefail
MRIO=$1
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
"$MRIO" demo --out "$OUT/demo" --no-plots >"$OUT/stdout" 2>"$OUT/stderr" || { cat "$OUT/stderr" >&2; fail "mrio demo exited non-zero"; }
for est in $("$MRIO" compare --help | sed -n 's/.*default: all: \([a-z,-]*\).*/\1/p' | tr ',' ' '); do
  grep -q "^| $est | [0-9]" "$OUT/stdout" || fail "no table row for $est in: $(cat "$OUT/stdout")"
  grep -q "^\"[^\"]*\",\"$est\",\"[^\"]*\",1," "$OUT/demo/compare.csv" || fail "compare.csv has no good run of $est"
done
[ "$(tail -n +2 "$OUT/demo/compare.csv" | wc -l)" -ge 5 ] || fail "compare.csv has fewer than five runs"
[ -f "$OUT/demo/tunnel_loop.bag" ] || fail "no simulated bag"
echo "demo: ok"
