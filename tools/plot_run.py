#!/usr/bin/python3
"""Plots MRIO run folders (written by `mrio run`): top-down trajectories over the radar map,
height, velocity against the radar ego-velocity, and the accelerometer offset estimate.

    /usr/bin/python3 tools/plot_run.py OUT.png RUN_DIR [RUN_DIR ...] [--gt GT.tum] [--truth SIM.json] [--title T]

With --gt, the position error over distance (errors.csv, written by `mrio compare`); with --truth
(the sidecar JSON of `mrio sim`), the true accelerometer bias next to the estimates.

Uses Debian's python3-matplotlib and python3-numpy (run it with /usr/bin/python3).
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_tum(path):
    rows = [line.split() for line in open(path) if line.strip() and not line.startswith("#")]
    return np.array(rows, dtype=float).reshape(-1, 8)


def read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def read_pcd(path):
    """x, y, z of an MRIO map (binary or ascii PCD with fields x y z)."""
    with open(path, "rb") as f:
        header = {}
        while True:
            line = f.readline().decode("ascii", "replace").strip()
            if not line:
                return np.zeros((0, 3))
            key, _, value = line.partition(" ")
            header[key] = value
            if key == "DATA":
                break
        n = int(header.get("POINTS", "0"))
        if n == 0:
            return np.zeros((0, 3))
        if header["DATA"] == "binary":
            return np.frombuffer(f.read(12 * n), dtype="<f4").reshape(n, 3)
        return np.loadtxt(f, max_rows=n).reshape(n, -1)[:, :3]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--gt")
    ap.add_argument("--truth", help="sidecar JSON of mrio sim (true bias history)")
    ap.add_argument("--title", default="")
    args = ap.parse_args()

    fig, ax = plt.subplots(3, 2, figsize=(13, 14))
    top, height, vel, bias, err, yaw = ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 0], ax[2, 1]
    gt = read_tum(args.gt) if args.gt else None
    t0 = None
    n_bias_runs = 0
    for i, run in enumerate(args.runs):
        name = os.path.basename(os.path.normpath(run))
        traj = read_tum(os.path.join(run, "trajectory.tum"))
        if t0 is None:
            t0 = traj[0, 0] if gt is None else min(traj[0, 0], gt[0, 0])
        if i == 0 and os.path.exists(os.path.join(run, "map.pcd")):
            m = read_pcd(os.path.join(run, "map.pcd"))
            if len(m):
                top.scatter(m[:, 0], m[:, 1], s=0.3, c="0.75", label="radar map (%s)" % name, rasterized=True)
        top.plot(traj[:, 1], traj[:, 2], lw=1.5, label=name)
        height.plot(traj[:, 0] - t0, traj[:, 3], label=name)
        v = read_csv(os.path.join(run, "velocity.csv"))
        speed = np.sqrt(v["vx_b"] ** 2 + v["vy_b"] ** 2 + v["vz_b"] ** 2)
        vel.plot(v["t"] - t0, speed, label="%s speed" % name)
        if i == 0:
            # Solves from the few points a standstill leaves come with sigmas of metres per second.
            sigma = np.maximum(np.maximum(v["radar_sx"], v["radar_sy"]), v["radar_sz"])
            ok = (v["radar_ok"] > 0) & (sigma < 0.5)
            rs = np.sqrt(v["radar_vx_b"] ** 2 + v["radar_vy_b"] ** 2 + v["radar_vz_b"] ** 2)
            vel.plot(v["t"][ok] - t0, rs[ok], ".", ms=2, c="k", label="radar ego-velocity")
        errors = os.path.join(run, "errors.csv")
        if os.path.exists(errors):
            e = read_csv(errors)
            err.plot(e["distance"], e["error_2d"], label=name)
            yaw.plot(e["distance"], e["yaw_error_deg"], label=name)
        b = read_csv(os.path.join(run, "bias.csv"))
        if not np.any(b["bax"]) and not np.any(b["bay"]):
            continue  # an estimator without an accelerometer offset
        # Colour per axis, line style per estimator (truth dashed), so every curve is named.
        style = ("-", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))[n_bias_runs % 4]
        n_bias_runs += 1
        for axis, c in zip("xyz", "rgb"):
            bias.plot(b["t"] - t0, b["ba" + axis], color=c, ls=style, lw=1.2, label="%s b_a%s" % (name, axis))
    if args.truth:
        import json

        truth = json.load(open(args.truth))
        hist = truth["bias_history"]
        q = truth["rig"]["imu"]["T_bi"]["rotation_xyzw"]
        x, y, z, w = q
        R_bi = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        b_true = np.array(hist["accel"]) @ R_bi.T if hist["frame"] == "imu" else np.array(hist["accel"])
        t_true = np.array(hist["t_s"]) + truth["t0_ns"] * 1e-9 - t0
        for i, (axis, c) in enumerate(zip("xyz", "rgb")):
            bias.plot(t_true, b_true[:, i], c + "--", lw=1, label="true b_a" + axis)
    if gt is not None:
        top.plot(gt[:, 1], gt[:, 2], "k--", lw=1, label="ground truth")
        height.plot(gt[:, 0] - t0, gt[:, 3], "k--", lw=1, label="ground truth")
    top.set_aspect("equal", "datalim")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("top-down trajectory over the radar map")
    height.set_xlabel("t [s]")
    height.set_ylabel("z [m]")
    vel.set_xlabel("t [s]")
    vel.set_ylabel("speed [m/s]")
    bias.set_xlabel("t [s]")
    bias.set_ylabel("accelerometer offset, body frame [m/s^2]")
    err.set_xlabel("distance travelled [m]")
    err.set_ylabel("2D position error [m]")
    err.set_title("position error over distance")
    yaw.set_xlabel("distance travelled [m]")
    yaw.set_ylabel("yaw error [deg]")
    for a in ax.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=6 if a is bias else 8, ncol=2 if a is bias else 1)
    if args.title:
        fig.suptitle(args.title)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print("wrote", args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
