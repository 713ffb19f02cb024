#!/usr/bin/python3
"""How well can any estimator know the heading of a run, when nothing but the gyro and its
standstills observe it? Prints the lower bounds on the 2D position error (RMS over the run, first
pose aligned, as `mrio eval` does), the yaw error and the yaw-rate bias error (after the first 60 s,
as `mrio compare` reports bias errors), for a causal estimator (a filter: mrio-ekf, dead
reckoning) and for a two-sided one (a smoother that has the whole run: mrio-batch; mrio-window
with its trail comes close).

The model: a linear Kalman filter (and its Rauch-Tung-Striebel smoother) on [p_x, p_y, yaw, b_z]
along the true path, with the true speed as an exact input; the gyro reads the yaw rate plus b_z
plus white noise (noise density), b_z is a random walk, and the interior of each standstill
(--settle / --lookahead left out, as mrio-ekf does) measures b_z through the gyro's zero rate while
the heading holds.
Radar speed errors, tilt and everything else are left out, so real estimators sit above these
figures on average (the bounds are expected RMS values: one run may fall below them). MRIO's radars cannot lift the bound: over their lever arms (~0.2 m) the Doppler's yaw rate per
radar cycle is two orders of magnitude noisier than the gyro's.

Usage (Debian's /usr/bin/python3 with python3-numpy):
  heading_bound.py GT.tum [--sidecar X.json] [--stops 0-6.3,124.8-128.1] [--noise-density ND]
                   [--walk Q] [--settle 0.8] [--lookahead 0.6]
GT.tum: ground truth (TUM). --sidecar: an `mrio sim` X.json or an independent_sim.py X.truth.json,
for the standstills and the gyro's noise density and bias random walk (for `mrio sim`'s Pixhawk,
whose bias also drifts with temperature, the walk alone understates the drift). Flags override it.
"""
import argparse
import json
import math
import sys

try:
    import numpy as np
except ImportError:
    sys.exit("heading_bound: needs Debian's /usr/bin/python3 with python3-numpy")


def load_sidecar(path):
    """(standstills [(a, b)] in s from the run's start, noise density, walk) from a sidecar."""
    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit("heading_bound: cannot read %s: %s" % (path, e))
    if "standstills_s" in d:  # mrio sim
        g = d["imu_profile"]["gyro"]
        return [tuple(s) for s in d["standstills_s"]], g["noise_density"], g["bias_random_walk"]
    if "trajectory" in d and "imu" in d:  # independent_sim.py
        return ([tuple(s) for s in d["trajectory"]["standstills"]], d["imu"]["gyro_noise_density"],
                d["imu"]["gyro_bias_random_walk"])
    sys.exit("heading_bound: %s is neither an `mrio sim` sidecar nor an independent_sim.py truth file" % path)


def bounds(t_gt, p_gt, stops, noise_density, walk, settle=0.8, lookahead=0.6, dt=0.05, after_s=60.0):
    """dict of RMS bounds: causal / smoother 2D position [m], yaw [rad], yaw-rate bias [rad/s]."""
    t = np.arange(0.0, t_gt[-1] - t_gt[0], dt)
    px = np.interp(t, t_gt - t_gt[0], p_gt[:, 0])
    py = np.interp(t, t_gt - t_gt[0], p_gt[:, 1])
    vx, vy = np.gradient(px, dt), np.gradient(py, dt)
    observed = np.zeros(len(t), bool)
    for a, b in stops:
        observed |= (t >= a + settle) & (t <= b - lookahead)
    n = len(t)
    P = np.diag([1e-12, 1e-12, 1e-12, 1e-2 ** 2])  # first pose known, bias not (0.6 deg/s)
    Pf, Pp, F = np.empty((n, 4, 4)), np.empty((n, 4, 4)), np.empty((n, 4, 4))
    Q = np.diag([0.0, 0.0, noise_density ** 2 * dt, walk ** 2 * dt])
    r = noise_density ** 2 / dt  # one gyro sample per step, white
    Q_still = np.diag([0.0, 0.0, 0.0, walk ** 2 * dt])
    for k in range(n):
        Fk = np.eye(4)
        Fk[0, 2], Fk[1, 2] = -vy[k] * dt, vx[k] * dt
        if not observed[k]:  # at a standstill the yaw rate is known to be zero: the heading holds
            Fk[2, 3] = -dt
        P = Fk @ P @ Fk.T + (Q_still if observed[k] else Q)
        F[k], Pp[k] = Fk, P
        if observed[k]:
            K = P[:, 3] / (P[3, 3] + r)
            P = P - np.outer(K, P[3, :])
        Pf[k] = P
    Ps = Pf.copy()
    for k in range(n - 2, -1, -1):
        C = Pf[k] @ F[k + 1].T @ np.linalg.pinv(Pp[k + 1])
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pp[k + 1]) @ C.T
    late = t > after_s
    out = {}
    for name, S in (("causal", Pf), ("smoother", Ps)):
        out[name] = dict(position_2d=math.sqrt(max(0.0, (S[:, 0, 0] + S[:, 1, 1]).mean())),
                         yaw=math.sqrt(max(0.0, S[:, 2, 2].mean())),
                         yaw_rate_bias=math.sqrt(max(0.0, S[late, 3, 3].mean())) if late.any() else float("nan"))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("gt")
    ap.add_argument("--sidecar")
    ap.add_argument("--stops", help="standstills as a-b,c-d in s from the first ground-truth pose")
    ap.add_argument("--noise-density", type=float, help="gyro white noise [rad/s/sqrt(Hz)]")
    ap.add_argument("--walk", type=float, help="gyro bias random walk [rad/s/sqrt(s)]")
    ap.add_argument("--settle", type=float, default=0.8, help="left out at a standstill's start [s]")
    ap.add_argument("--lookahead", type=float, default=0.6, help="left out at its end [s]")
    a = ap.parse_args()
    stops, nd, q = [], None, None
    if a.sidecar:
        stops, nd, q = load_sidecar(a.sidecar)
    if a.stops:
        try:
            stops = [(float(s.split("-")[0]), float(s.split("-")[1])) for s in a.stops.split(",")]
        except (ValueError, IndexError):
            sys.exit("heading_bound: --stops wants a-b,c-d (seconds from the first pose), not '%s'" % a.stops)
    nd = a.noise_density if a.noise_density is not None else nd
    q = a.walk if a.walk is not None else q
    if nd is None or q is None or not stops:
        sys.exit("heading_bound: give --sidecar, or --stops, --noise-density and --walk")
    try:
        gt = np.loadtxt(a.gt, comments="#", ndmin=2)
    except (OSError, ValueError) as e:
        sys.exit("heading_bound: cannot read %s: %s" % (a.gt, e))
    if gt.ndim != 2 or gt.shape[1] < 8 or len(gt) < 2:
        sys.exit("heading_bound: %s is not a TUM trajectory (t x y z qx qy qz qw)" % a.gt)
    b = bounds(gt[:, 0], gt[:, 1:3], stops, nd, q, a.settle, a.lookahead)
    print("%s: %d standstills, gyro %.3g rad/s/sqrt(Hz), bias walk %.3g rad/s/sqrt(s)" % (a.gt, len(stops), nd, q))
    for name in ("causal", "smoother"):
        x = b[name]
        print("  %-8s 2D RMSE >= %.3f m, yaw RMSE >= %.3f deg, yaw-rate bias after 60 s >= %.4f deg/s"
              % (name, x["position_2d"], math.degrees(x["yaw"]), math.degrees(x["yaw_rate_bias"])))


if __name__ == "__main__":
    main()
