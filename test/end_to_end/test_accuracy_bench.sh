#!/usr/bin/env bash
# tools/scripts/accuracy_bench.sh end to end on its smallest case: two seeds of one group through
# one estimator must print the summary over both runs; a bad argument must fail naming itself.
# usage: test_accuracy_bench.sh MRIO_BINARY
set -euo pipefail
MRIO=$1
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

log="$OUT/stdout"
"$ROOT/tools/scripts/accuracy_bench.sh" --seeds 2 --groups loop-pixhawk -e dead-reckoning --mrio "$MRIO" \
  -o "$OUT/bench" >"$log" 2>"$OUT/stderr" || { cat "$OUT/stderr" >&2; fail "the bench exited non-zero"; }
grep -q '^== loop-pixhawk, seeds 1-2' "$log" || fail "no group heading in: $(cat "$log")"
grep -q '^Over 2 bags' "$log" || fail "no summary over the two runs in: $(cat "$log")"
grep -q '^| dead-reckoning | 2 of 2 | ' "$log" || fail "no dead-reckoning row over 2 of 2 runs in: $(cat "$log")"
[ "$(grep -c 'dead-reckoning' "$OUT/bench/loop-pixhawk/compare.csv")" -eq 2 ] || fail "compare.csv lacks the two runs"
[ -f "$OUT/bench/bags/loop-pixhawk_2.bag" ] || fail "the seed-2 bag was not simulated"

# Bad arguments name themselves and exit 2 before anything runs.
rc=0
"$ROOT/tools/scripts/accuracy_bench.sh" --seeds 0 --mrio "$MRIO" -o "$OUT/x" 2>"$OUT/err0" || rc=$?
[ "$rc" -eq 2 ] && grep -q "seeds must be a positive integer" "$OUT/err0" || fail "--seeds 0: rc $rc, $(cat "$OUT/err0")"
rc=0
"$ROOT/tools/scripts/accuracy_bench.sh" --groups nowhere --seeds 1 --mrio "$MRIO" -o "$OUT/y" >/dev/null 2>"$OUT/err1" || rc=$?
[ "$rc" -eq 2 ] && grep -q "unknown group 'nowhere'" "$OUT/err1" || fail "unknown group: rc $rc, $(cat "$OUT/err1")"
# A simulator that fails stops the bench, naming the group, the seed and the log, and leaves no bag.
rc=0
"$ROOT/tools/scripts/accuracy_bench.sh" --seeds 1 --groups loop-vn100 --mrio /bin/false -o "$OUT/z" >/dev/null 2>"$OUT/err2" || rc=$?
[ "$rc" -eq 1 ] && grep -q "simulating loop-vn100 seed 1 failed" "$OUT/err2" || fail "failing simulator: rc $rc, $(cat "$OUT/err2")"
[ ! -e "$OUT/z/bags/loop-vn100_1.bag" ] || fail "a failed simulation left its bag"
echo "accuracy_bench: ok"
