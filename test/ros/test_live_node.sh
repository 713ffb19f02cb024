#!/usr/bin/env bash
# The live node end to end on a real ROS master: `rosbag play` a simulated run into mrio_node,
# then check its trajectory against the ground truth and against the same estimator run offline
# on the same bag (`mrio run`): live and recorded input must give the same estimate.
# usage: test_live_node.sh MRIO MRIO_NODE ESTIMATOR ; exit 77 (skipped) without roscore / rosbag.
set -euo pipefail
MRIO=$1 NODE=$2 EST=$3
PY=/usr/bin/python3
for tool in roscore rosbag; do
  command -v "$tool" >/dev/null || { echo "SKIP: $tool not installed (Debian: python3-roslaunch, python3-rosbag)"; exit 77; }
done
WORK=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT
PORT=$((20000 + RANDOM % 20000))
export ROS_MASTER_URI=http://127.0.0.1:$PORT ROS_IP=127.0.0.1 ROS_HOME=$WORK/ros ROS_LOG_DIR=$WORK/ros/log

"$MRIO" sim --scenario tunnel_loop --duration-scale 0.3 --seed 3 --out "$WORK/sim.bag" --quiet
roscore -p "$PORT" >"$WORK/roscore.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  "$PY" -c "import rosgraph,sys; sys.exit(0 if rosgraph.is_master_online() else 1)" 2>/dev/null && break
  sleep 0.2
done
"$PY" -c "import rosgraph,sys; sys.exit(0 if rosgraph.is_master_online() else 1)" || { cat "$WORK/roscore.log"; echo "FAIL: no master"; exit 1; }

"$NODE" _estimator:="$EST" _output_dir:="$WORK/live" __name:=mrio_test >"$WORK/node.log" 2>&1 &
node=$!
pids+=($node)
sleep 2  # subscribed to /tf_static before the player starts
rosbag play --quiet --rate 4 "$WORK/sim.bag" >"$WORK/play.log" 2>&1
sleep 1
kill -INT "$node"
wait "$node" || { cat "$WORK/node.log"; echo "FAIL: mrio_node exited with an error"; exit 1; }

"$MRIO" run "$WORK/sim.bag" --estimator "$EST" --out "$WORK/offline" >/dev/null
"$MRIO" eval --est "$WORK/live/trajectory.tum" --gt "$WORK/sim.gt.tum" --json >"$WORK/live.json"
"$MRIO" eval --est "$WORK/offline/trajectory.tum" --gt "$WORK/sim.gt.tum" --json >"$WORK/offline.json"
"$PY" - "$WORK/live.json" "$WORK/offline.json" "$WORK/live/summary.json" <<'PYEOF'
import json, sys
live, off, summary = (json.load(open(p)) for p in sys.argv[1:4])
print(f"live: {live['n_est']} states, 2D RMSE {live['rmse_2d_m']:.3f} m; offline: {off['n_est']} states, "
      f"2D RMSE {off['rmse_2d_m']:.3f} m; late-dropped {summary['late_dropped']}")
ok = True
# Bounds: the node may miss the player's first messages (discovery polls the master every 0.5 s),
# so it can start a little later than the offline run; everything after must match it closely.
if not summary["ok"]: print("FAIL: summary says", summary["error"]); ok = False
if live["n_est"] < 0.95 * off["n_est"]: print("FAIL: the node yielded too few states"); ok = False
if live["rmse_2d_m"] > 0.30: print("FAIL: live 2D RMSE above 0.30 m (a 60 s loop; offline is ~0.05)"); ok = False
if abs(live["rmse_2d_m"] - off["rmse_2d_m"]) > 0.05: print("FAIL: live and offline differ by > 5 cm"); ok = False
sys.exit(0 if ok else 1)
PYEOF
