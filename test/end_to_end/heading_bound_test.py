#!/usr/bin/python3
"""tools/scripts/heading_bound.py against closed forms.

A standstill of Ts seconds, then a straight drive at v for D seconds; the gyro bias is constant
(walk 0). The standstill measures the bias to sigma_b^2 = nd^2 / Ts and the heading holds; driving,
the heading error is e_b t + W(t) (W: the gyro's white noise integrated, variance nd^2 t), and the
cross-track error v * integral of it, with variance v^2 (sigma_b^2 t^4 / 4 + nd^2 t^3 / 3). The
causal bound is the root of its mean over the run (zero while standing), the bias bound sigma_b.
Dropping the gyro white noise, halving the cross-track Jacobian or letting the heading drift at a
standstill each fails it (checked): they move these by 6-12 %; the discretisation (dt = 0.05 s) by < 2 %.
A second case: with a second standstill at the end, the smoother's bound must fall below the
causal one (it knows the bias from both ends), and both stay finite.

Usage: heading_bound_test.py. Exit 77 (skipped) where Debian's python3-numpy is missing.
"""
import math
import os
import sys

try:
    import numpy as np
except ImportError:
    print("skipped: python3-numpy is missing")
    sys.exit(77)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tools", "scripts"))
import heading_bound  # noqa: E402

failures = []


def check(name, got, want, rel):
    ok = abs(got - want) <= rel * abs(want)
    print("%-40s %.6g (expected %.6g, within %.0f %%): %s" % (name, got, want, 100 * rel, "ok" if ok else "FAIL"))
    if not ok:
        failures.append(name)


nd, Ts, D, v, dt = 7e-5, 6.0, 120.0, 0.6, 0.05
t = np.arange(0.0, Ts + D + dt / 2, 0.01)
x = np.where(t < Ts, 0.0, v * (t - Ts))
p = np.stack([x, np.zeros_like(x)], 1)
b = heading_bound.bounds(t, p, [(0.0, Ts)], nd, 0.0, settle=0.0, lookahead=0.0, dt=dt, after_s=Ts)

sb2 = nd * nd / Ts
tau = np.arange(0.0, D, dt)
var_y = v * v * (sb2 * tau ** 4 / 4 + nd * nd * tau ** 3 / 3)
n_still = int(round(Ts / dt))
want_pos = math.sqrt(var_y.sum() / (n_still + len(tau)))
want_yaw = math.sqrt((sb2 * tau ** 2 + nd * nd * tau).sum() / (n_still + len(tau)))
check("causal 2D bound [m]", b["causal"]["position_2d"], want_pos, 0.02)
check("causal yaw bound [rad]", b["causal"]["yaw"], want_yaw, 0.02)
check("bias bound [rad/s]", b["causal"]["yaw_rate_bias"], math.sqrt(sb2), 0.02)

# Standstills at both ends: the smoother knows more than the filter, and the bias twice as well.
t2 = np.arange(0.0, 2 * Ts + D + dt / 2, 0.01)
x2 = np.clip(v * (t2 - Ts), 0.0, v * D)
p2 = np.stack([x2, np.zeros_like(x2)], 1)
b2 = heading_bound.bounds(t2, p2, [(0.0, Ts), (Ts + D, 2 * Ts + D)], nd, 0.0, settle=0.0, lookahead=0.0,
                          dt=dt, after_s=0.0)
ok = (0.0 < b2["smoother"]["position_2d"] < 0.8 * b2["causal"]["position_2d"]
      and all(math.isfinite(b2[k][m]) for k in b2 for m in b2[k]))
print("two standstills: smoother %.4f m < 0.8 x causal %.4f m: %s"
      % (b2["smoother"]["position_2d"], b2["causal"]["position_2d"], "ok" if ok else "FAIL"))
if not ok:
    failures.append("smoother below causal")
sys.exit(1 if failures else 0)
