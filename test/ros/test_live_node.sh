#!/usr/bin/env bash
# The live node end to end on a real ROS master: `rosbag play` a simulated run into mrio_node,
# then check its trajectory against the same estimator run offline on the same bag (`mrio run`):
# live and recorded input must give the same estimate, and the ground truth bounds both.
# usage: test_live_node.sh MRIO MRIO_NODE ESTIMATOR ; exit 77 (skipped) without roscore / rosbag.
# ESTIMATOR mrio-batch checks instead that the node refuses it (it needs the whole recording).
set -euo pipefail
MRIO=$1 NODE=$2 EST=$3
PY=/usr/bin/python3
for tool in roscore rosbag; do
  command -v "$tool" >/dev/null || { echo "SKIP: $tool not installed (Debian: python3-roslaunch, python3-rosbag)"; exit 77; }
done
WORK=$(mktemp -d)
pgids=()
cleanup() {
  for g in "${pgids[@]}"; do kill -TERM -- "-$g" 2>/dev/null || true; done
  rm -rf "$WORK"
}
trap cleanup EXIT INT TERM
fail() { for f in "$WORK"/*.log; do echo "--- $f"; tail -n 30 "$f"; done; echo "FAIL: $*"; exit 1; }
# A port nobody listens on, so the master is ours alone.
PORT=$("$PY" -c "import socket; s=socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
export ROS_MASTER_URI=http://127.0.0.1:$PORT ROS_IP=127.0.0.1 ROS_HOME=$WORK/ros ROS_LOG_DIR=$WORK/ros/log

"$MRIO" sim --scenario tunnel_loop --duration-scale 0.3 --seed 3 --baro --out "$WORK/sim.bag" --quiet
# No wall-time cap on the window's solves, so that live and offline runs are deterministic even on
# a loaded machine (or under sanitizers): then they must agree to the millimetre. The barometer goes
# through the node's pressure subscription too.
printf 'input:\n  pressure_topic: /baro\nestimators:\n  mrio_window:\n    max_solve_time_s: 60.0\n' >"$WORK/config.yaml"
setsid roscore -p "$PORT" >"$WORK/roscore.log" 2>&1 &
core=$!
pgids+=($core)
online() { "$PY" -c "import rosgraph,sys; sys.exit(0 if rosgraph.is_master_online() else 1)" 2>/dev/null; }
for _ in $(seq 150); do online && break; kill -0 "$core" 2>/dev/null || fail "roscore exited"; sleep 0.2; done
online || fail "no master on port $PORT after 30 s"

# An estimator that needs the whole recording is refused at start, with what to do instead.
if [ "$EST" = mrio-batch ]; then
  rc=0
  timeout 60 "$NODE" _estimator:="$EST" _output_dir:="$WORK/live" __name:=mrio_test >"$WORK/node.log" 2>&1 || rc=$?
  { [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ]; } || fail "mrio_node did not refuse $EST (exit $rc)"
  grep -q "cannot run live" "$WORK/node.log" || fail "the node's log does not say why it refused $EST"
  echo "mrio_node refused $EST (exit $rc): $(grep -o "$EST smooths[^;]*" "$WORK/node.log" | head -1)"
  exit 0
fi

# ~max_delay only matters for a silent topic (the simulated radars send empty clouds): 10 s of header
# time leaves a loaded CI machine room, where per-topic connections drain at different speeds.
setsid "$NODE" _estimator:="$EST" _config:="$WORK/config.yaml" _output_dir:="$WORK/live" _max_delay:=10.0 __name:=mrio_test >"$WORK/node.log" 2>&1 &
node=$!
pgids+=($node)
# --delay: the player waits after advertising, so the node (which polls the master every 0.5 s)
# has subscribed to every topic before the first message.
rosbag play --quiet --delay 3 --rate 4 "$WORK/sim.bag" >"$WORK/play.log" 2>&1 || fail "rosbag play failed"
kill -0 "$node" 2>/dev/null || fail "mrio_node died during playback"
kill -INT "$node"
for _ in $(seq 600); do kill -0 "$node" 2>/dev/null || break; sleep 0.1; done
kill -0 "$node" 2>/dev/null && fail "mrio_node did not stop within 60 s of SIGINT"
wait "$node" || fail "mrio_node exited with an error"

"$MRIO" run "$WORK/sim.bag" --config "$WORK/config.yaml" --estimator "$EST" --out "$WORK/offline" >/dev/null
"$MRIO" eval --est "$WORK/live/trajectory.tum" --gt "$WORK/sim.gt.tum" --json >"$WORK/live.json"
"$MRIO" eval --est "$WORK/offline/trajectory.tum" --gt "$WORK/sim.gt.tum" --json >"$WORK/offline.json"
"$PY" - "$WORK" <<'PYEOF' || fail "live run does not match the offline run"
import json, sys
w = sys.argv[1]
live, off, summary = (json.load(open(f"{w}/{n}")) for n in ("live.json", "offline.json", "live/summary.json"))
def tum(path):
    return {line.split()[0]: [float(v) for v in line.split()[1:4]] for line in open(path) if line[0] != "#"}
a, b = tum(f"{w}/live/trajectory.tum"), tum(f"{w}/offline/trajectory.tum")
common = sorted(set(a) & set(b))
gap = max(sum((x - y) ** 2 for x, y in zip(a[t], b[t])) ** 0.5 for t in common) if common else float("inf")
print(f"live: {live['n_est']} states, 2D RMSE {live['rmse_2d_m']:.3f} m; offline: {off['n_est']} states, "
      f"2D RMSE {off['rmse_2d_m']:.3f} m; {len(common)} common stamps, largest position gap {gap:.4f} m; "
      f"late-dropped {summary['late_dropped']}")
ok = True
if not summary["ok"]: print("summary says", summary["error"]); ok = False
if summary["late_dropped"] != 0: print("messages were dropped as late"); ok = False
# Same messages, same estimator: the same states at the same stamps, up to the order of messages
# with equal stamps (the merger keeps arrival order, the bag reader its own).
if len(common) < 0.99 * off["n_est"]: print("fewer than 99 % of the offline states at the same stamps"); ok = False
if gap > 0.001: print("live and offline positions differ by more than 1 mm"); ok = False
if live["rmse_2d_m"] > 0.15: print("live 2D RMSE above 0.15 m on a 60 s loop"); ok = False
import re
if not any(re.match(r"barometer: [1-9][0-9]* slot heights", n) for n in summary.get("estimator_notes", [])):
    print("the node fused no barometer heights:", summary.get("estimator_notes")); ok = False
sys.exit(0 if ok else 1)
PYEOF
