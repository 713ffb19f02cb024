#!/usr/bin/env bash
# The accuracy benchmark behind the README's tables: simulates the standard groups of runs, runs
# `mrio compare` on each group and prints, per group, the summary over its bags (mean / median /
# worst 2D RMSE, mean 3D ATE, RTE, bias errors, real-time factor per estimator). Bags already in
# OUT/bags are reused, so a second call with other estimators or a config only re-runs them.
#
#   tools/scripts/accuracy_bench.sh [--seeds N] [--groups a,b] [--estimators a,b] [--config F]
#                                   [--out DIR] [--mrio PATH]
#
# Groups (seeds 1..N each; default N = 5, the six standard groups):
#   loop-pixhawk, loop-vn100, slope-pixhawk, slope-vn100   `mrio sim -s tunnel_loop|slope --imu I`
#   indep-loop, indep-slope                                tools/scripts/independent_sim.py (Pixhawk)
# Extra groups (only when named in --groups):
#   calm-loop, calm-slope      the same with a calmer gyro (bias walk 2e-6 rad/s/sqrt(s)) and static
#                              clutter removal off, so a standing robot still sees its walls
#   indep-vn100-loop, indep-vn100-slope  the second simulator with its VN-100 IMU
# Needs a built build/tools/mrio (or --mrio) and, for the indep-* groups, Debian's python3-numpy and
# python3-rosbag (tools/scripts/install_deps.sh installs both).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SEEDS=5
GROUPS_ARG="loop-pixhawk,loop-vn100,slope-pixhawk,slope-vn100,indep-loop,indep-slope"
ESTIMATORS="mrio-ekf,mrio-window,ekf-rio,dead-reckoning"
CONFIG=""
OUT="accuracy_bench"
MRIO="$ROOT/build/tools/mrio"
usage() { sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --groups) GROUPS_ARG="$2"; shift 2 ;;
    --estimators|-e) ESTIMATORS="$2"; shift 2 ;;
    --config|-c) CONFIG="$2"; shift 2 ;;
    --out|-o) OUT="$2"; shift 2 ;;
    --mrio) MRIO="$2"; shift 2 ;;
    -h|--help) usage 0 ;;
    *) echo "accuracy_bench: unknown argument '$1'" >&2; usage 2 ;;
  esac
done
case "$SEEDS" in '' | *[!0-9]* | 0) echo "accuracy_bench: --seeds must be a positive integer, not '$SEEDS'" >&2; exit 2 ;; esac
[ -x "$MRIO" ] || { echo "accuracy_bench: $MRIO is not built (cmake --build build --target mrio)" >&2; exit 2; }
[ -z "$CONFIG" ] || [ -f "$CONFIG" ] || { echo "accuracy_bench: config $CONFIG does not exist" >&2; exit 2; }
PY=/usr/bin/python3  # Debian's, where python3-rosbag and python3-numpy are installed
mkdir -p "$OUT/bags"

# simulate GROUP SEED BAG: writes BAG (and its ground truth and truth sidecar) unless it exists
simulate() {
  local group=$1 seed=$2 bag=$3
  [ -f "$bag" ] && return 0
  case "$group" in
    loop-pixhawk) "$MRIO" sim -s tunnel_loop --imu pixhawk --seed "$seed" --out "$bag" ;;
    loop-vn100) "$MRIO" sim -s tunnel_loop --imu vn100 --seed "$seed" --out "$bag" ;;
    slope-pixhawk) "$MRIO" sim -s slope --imu pixhawk --seed "$seed" --out "$bag" ;;
    slope-vn100) "$MRIO" sim -s slope --imu vn100 --seed "$seed" --out "$bag" ;;
    indep-loop) "$PY" "$ROOT/tools/scripts/independent_sim.py" --scenario loop --seed "$seed" -o "$bag" ;;
    indep-slope) "$PY" "$ROOT/tools/scripts/independent_sim.py" --scenario slope --seed "$seed" -o "$bag" ;;
    indep-vn100-loop | indep-vn100-slope)
      "$PY" "$ROOT/tools/scripts/independent_sim.py" --scenario "${group#indep-vn100-}" --seed "$seed" \
        --imu vn100 -o "$bag" ;;
    calm-loop | calm-slope)
      "$PY" "$ROOT/tools/scripts/independent_sim.py" --scenario "${group#calm-}" --seed "$seed" \
        --gyro-bias-walk 2e-6 --clutter-removal off -o "$bag" ;;
  esac
}

status=0
IFS=',' read -r -a groups <<<"$GROUPS_ARG"
for group in "${groups[@]}"; do
  case "$group" in
    loop-pixhawk | loop-vn100 | slope-pixhawk | slope-vn100 | indep-loop | indep-slope | calm-loop | calm-slope | \
      indep-vn100-loop | indep-vn100-slope) ;;
    *) echo "accuracy_bench: unknown group '$group' (see --help)" >&2; exit 2 ;;
  esac
done
for group in "${groups[@]}"; do
  bags=()
  for seed in $(seq 1 "$SEEDS"); do
    echo "accuracy_bench: $group seed $seed" >&2
    bag="$OUT/bags/${group}_$seed.bag"
    if ! simulate "$group" "$seed" "$bag" >"$OUT/bags/${group}_$seed.log" 2>&1; then
      rm -f "$bag"  # a partial bag must not be taken for a finished one next time
      echo "accuracy_bench: simulating $group seed $seed failed ($OUT/bags/${group}_$seed.log):" >&2
      tail -5 "$OUT/bags/${group}_$seed.log" >&2
      exit 1
    fi
    bags+=("$bag")
  done
  log="$OUT/$group.log"
  args=(compare "${bags[@]}" -e "$ESTIMATORS" --no-plots -o "$OUT/$group")
  [ -z "$CONFIG" ] || args+=(-c "$CONFIG")
  rc=0
  "$MRIO" "${args[@]}" >"$log" 2>&1 || rc=$?
  echo
  echo "== $group, seeds 1-$SEEDS (per-run tables in $log, figures in $OUT/$group/compare.csv)"
  if [ "$SEEDS" -gt 1 ]; then
    sed -n '/^Over [0-9]* bags/,/^figures of every run/p' "$log" | sed '$d'
  else
    sed -n '/^| Method/,/^runs in/p' "$log" | sed '$d'
  fi
  if [ "$rc" -ne 0 ]; then
    grep '^mrio compare:' "$log" >&2 || tail -5 "$log" >&2
    status=1
  fi
done
exit "$status"
