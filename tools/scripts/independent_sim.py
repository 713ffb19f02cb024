#!/usr/bin/env python3
# -*- coding: utf-8 -*-
"""
Independent simulator of a six-radar + IMU ground-robot recording (ROS 1 bag).

A second generator, written from scratch by someone who had not read MRIO's own simulator
(tools/sim): only the paper's rig description and IMU table, and general sensor physics. Its
conventions and modelling choices differ on purpose (400 Hz IMU mounted -90 deg about z, other
topic names, another radar and bias model), so an estimator tuned to one simulator shows it on the
other. test/end_to_end/cross_generator.py runs MRIO's estimators on one of its loops.

Usage:
  /usr/bin/python3 tools/scripts/independent_sim.py --scenario loop|slope --seed N [--imu pixhawk|vn100]
                          [--clutter-removal on|off] -o OUT.bag [--selfcheck]

Outputs OUT.bag, OUT.gt.tum, OUT.truth.json  (OUT = output path without ".bag").

Conventions (all frames right-handed):
  world      ENU, z up, origin = start position of base_link.
  base_link  x forward, y left, z up; origin 0.12 m above the floor (axle height).
  radar_*    x boresight, y left, z up (ti_mmwave_rospkg convention).
  imu_link   REP-103 body frame of the IMU (z up when level), rotated -90 deg about z
             relative to base_link (IMU x = robot right, IMU y = robot forward).
  Extrinsic "base_link -> X" = pose of frame X in base_link: p_base = R p_X + t.
  IMU model: accel = R_wi^T (a_imu - g_w) + b_a + n_a,  g_w = (0,0,-9.81)
             gyro  = omega_imu + b_g + n_g.
  Radar Doppler: positive when range increases; static point at unit direction u (radar
             frame) has v_d = -u . v_r,  v_r = R_br^T (v_b + omega_b x t_br).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

GRAV = 9.81
T0_SEC = 1700000000
T0_NS = T0_SEC * 1000000000
IMU_RATE = 400.0
GT_RATE = 100.0
RADAR_RATE = 10.0
DOPPLER_STEP = 0.1249          # m/s, measured on the real IWR6843AOP recording (shared README)
DEG = math.pi / 180.0

# ----------------------------------------------------------------------------------------
# rotation helpers (vectorised, last two axes are the matrix)
# ----------------------------------------------------------------------------------------


def _rot(axis, a):
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = {'x': (1, 2), 'y': (2, 0), 'z': (0, 1)}[axis]
    k = 3 - i - j
    R[..., k, k] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rotx(a):
    return _rot('x', a)


def roty(a):
    return _rot('y', a)


def rotz(a):
    return _rot('z', a)


def mm(A, B):
    return np.einsum('...ij,...jk->...ik', A, B)


def mv(R, v):
    return np.einsum('...ij,...j->...i', R, v)


def mtv(R, v):
    return np.einsum('...ji,...j->...i', R, v)


def skew(v):
    v = np.asarray(v, float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def expso3(w):
    w = np.asarray(w, float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = skew(w)
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    A = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ths) / ths)
    B = np.where(small, 0.5 - th ** 2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    I = np.broadcast_to(np.eye(3), K.shape)
    return I + A * K + B * mm(K, K)


def vee_log(R):
    """rotation vector of R (small to moderate angles)."""
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(c)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    f = np.where(th < 1e-8, 0.5, th / (2.0 * np.sin(np.maximum(th, 1e-12))))
    return v * f[..., None]


def mat2quat(R):
    """rotation matrices -> quaternions (x, y, z, w), w >= 0."""
    R = np.asarray(R, float)
    shp = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.zeros((R.shape[0], 4))
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    d = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    k = np.argmax(d, 1)
    for case in range(4):
        m = k == case
        if not np.any(m):
            continue
        r = R[m]
        if case == 0:
            t = np.sqrt(1.0 + tr[m]) * 2
            q[m, 3] = 0.25 * t
            q[m, 0] = (r[:, 2, 1] - r[:, 1, 2]) / t
            q[m, 1] = (r[:, 0, 2] - r[:, 2, 0]) / t
            q[m, 2] = (r[:, 1, 0] - r[:, 0, 1]) / t
        elif case == 1:
            t = np.sqrt(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2]) * 2
            q[m, 3] = (r[:, 2, 1] - r[:, 1, 2]) / t
            q[m, 0] = 0.25 * t
            q[m, 1] = (r[:, 0, 1] + r[:, 1, 0]) / t
            q[m, 2] = (r[:, 0, 2] + r[:, 2, 0]) / t
        elif case == 2:
            t = np.sqrt(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2]) * 2
            q[m, 3] = (r[:, 0, 2] - r[:, 2, 0]) / t
            q[m, 0] = (r[:, 0, 1] + r[:, 1, 0]) / t
            q[m, 1] = 0.25 * t
            q[m, 2] = (r[:, 1, 2] + r[:, 2, 1]) / t
        else:
            t = np.sqrt(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1]) * 2
            q[m, 3] = (r[:, 1, 0] - r[:, 0, 1]) / t
            q[m, 0] = (r[:, 0, 2] + r[:, 2, 0]) / t
            q[m, 1] = (r[:, 1, 2] + r[:, 2, 1]) / t
            q[m, 2] = 0.25 * t
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shp + (4,))


def quat2mat(q):
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def continuous_quats(q):
    """flip signs so consecutive quaternions have positive dot product."""
    q = q.copy()
    dots = np.sum(q[1:] * q[:-1], axis=1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


# ----------------------------------------------------------------------------------------
# smooth primitives
# ----------------------------------------------------------------------------------------


def S5(x):
    """quintic smootherstep, clipped to [0,1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def S5d(x):
    xc = np.clip(x, 0.0, 1.0)
    return 30.0 * xc * xc * (1.0 - xc) ** 2


def S5i(x):
    """integral of S5 from 0 to x."""
    x = np.asarray(x, float)
    xc = np.clip(x, 0.0, 1.0)
    base = xc ** 4 * (xc * (xc - 3.0) + 2.5)
    return np.where(x > 1.0, 0.5 + (x - 1.0), base)


class Bumps:
    """curvature kappa(s) = sum k * (S5((s-a)/Lt) - S5((s-a-Lt-Lc)/Lt)); heading change k*(Lt+Lc)."""

    def __init__(self, items):
        self.items = list(items)

    def kappa(self, s):
        out = np.zeros_like(s, dtype=float)
        for a, Lt, Lc, k in self.items:
            out += k * (S5((s - a) / Lt) - S5((s - a - Lt - Lc) / Lt))
        return out

    def integ(self, s):
        out = np.zeros_like(s, dtype=float)
        for a, Lt, Lc, k in self.items:
            out += k * Lt * (S5i((s - a) / Lt) - S5i((s - a - Lt - Lc) / Lt))
        return out


class SineSum:
    """f(s) = sum c sin(k s + p) (- its value at 0 if zero_at0)."""

    def __init__(self, terms, zero_at0):
        self.terms = list(terms)
        self.off = sum(c * math.sin(p) for c, k, p in terms) if zero_at0 else 0.0

    def f(self, s):
        return sum(c * np.sin(k * s + p) for c, k, p in self.terms) - self.off

    def f1(self, s):
        return sum(c * k * np.cos(k * s + p) for c, k, p in self.terms)

    def f2(self, s):
        return sum(-c * k * k * np.sin(k * s + p) for c, k, p in self.terms)


class GradeRamp:
    """grade h'(s) = G (S5((s-a1)/L1) - S5((s-a2)/L2))."""

    def __init__(self, G, a1, L1, a2, L2):
        self.G, self.a1, self.L1, self.a2, self.L2 = G, a1, L1, a2, L2

    def f(self, s):
        return self.G * (self.L1 * S5i((s - self.a1) / self.L1) - self.L2 * S5i((s - self.a2) / self.L2))

    def f1(self, s):
        return self.G * (S5((s - self.a1) / self.L1) - S5((s - self.a2) / self.L2))

    def f2(self, s):
        return self.G * (S5d((s - self.a1) / self.L1) / self.L1 - S5d((s - self.a2) / self.L2) / self.L2)


# ----------------------------------------------------------------------------------------
# path (horizontal arc length s), motion profile, trajectory
# ----------------------------------------------------------------------------------------


class Path:
    def __init__(self, bumps, psi0, height, roll, s_lo, s_hi, period=None, ds=0.01):
        self.b, self.psi0, self.h, self.r, self.period = bumps, psi0, height, roll, period
        lo, hi = (0.0, period) if period else (s_lo, s_hi)
        n = int(math.ceil((hi - lo) / ds))
        self.ds = (hi - lo) / n
        self.lo = lo
        grid = lo + self.ds * np.arange(n + 1)
        xi = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
        wq = np.array([5.0, 8.0, 5.0]) / 9.0
        pts = (grid[:-1] + self.ds / 2)[:, None] + (self.ds / 2) * xi[None, :]
        ps = self.psi_raw(pts)
        dx = (self.ds / 2) * (np.cos(ps) * wq).sum(1)
        dy = (self.ds / 2) * (np.sin(ps) * wq).sum(1)
        self.X = np.concatenate([[0.0], np.cumsum(dx)])
        self.Y = np.concatenate([[0.0], np.cumsum(dy)])
        self.DX = np.cos(self.psi_raw(grid))
        self.DY = np.sin(self.psi_raw(grid))
        self.n = n
        x0, y0 = self._herm(np.array([0.0]))
        self.X -= x0[0]
        self.Y -= y0[0]
        if period:
            self.closure = float(math.hypot(self.X[-1] - self.X[0], self.Y[-1] - self.Y[0]))
        else:
            self.closure = 0.0

    def wrap(self, s):
        return np.mod(s, self.period) if self.period else s

    def psi_raw(self, s):
        return self.psi0 + self.b.integ(s)

    def _herm(self, s):
        u = (s - self.lo) / self.ds
        i = np.clip(np.floor(u).astype(int), 0, self.n - 1)
        t = u - i
        t2, t3 = t * t, t * t * t
        h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2
        x = h00 * self.X[i] + h10 * self.ds * self.DX[i] + h01 * self.X[i + 1] + h11 * self.ds * self.DX[i + 1]
        y = h00 * self.Y[i] + h10 * self.ds * self.DY[i] + h01 * self.Y[i + 1] + h11 * self.ds * self.DY[i + 1]
        return x, y

    def geom(self, s):
        s = self.wrap(np.asarray(s, float))
        g = {}
        g['psi'] = self.psi_raw(s)
        g['kap'] = self.b.kappa(s)
        x, y = self._herm(s)
        g['pos'] = np.stack([x, y, self.h.f(s)], -1)
        g['h1'] = self.h.f1(s)
        g['h2'] = self.h.f2(s)
        g['phi'] = self.r.f(s)
        g['phi1'] = self.r.f1(s)
        g['theta'] = -np.arctan(g['h1'])
        g['thp'] = -g['h2'] / (1.0 + g['h1'] ** 2)
        return g

    def frame(self, s):
        """origin (on the path, i.e. base_link height) and R_path = Rz(psi)Ry(theta)Rx(phi)."""
        g = self.geom(s)
        R = mm(mm(rotz(g['psi']), roty(g['theta'])), rotx(g['phi']))
        return g['pos'], R, g


def ramp_eval(tau, D, v, T):
    """smooth move over distance D>0 with cruise speed v; accel = amax sin^2(pi t/T)."""
    amax = 2.0 * v / T
    Tc = D / v - T
    tot = 2 * T + Tc
    tau = np.clip(tau, 0.0, tot)
    w = 2 * np.pi / T

    def acc(t):
        x = amax * (t * t / 4 + T * T * (np.cos(w * t) - 1) / (8 * np.pi ** 2))
        xd = amax * (t / 2 - T * np.sin(w * t) / (4 * np.pi))
        xdd = amax * np.sin(np.pi * t / T) ** 2
        xddd = amax * np.pi / T * np.sin(w * t)
        return x, xd, xdd, xddd

    x = np.zeros_like(tau)
    xd = np.zeros_like(tau)
    xdd = np.zeros_like(tau)
    xddd = np.zeros_like(tau)
    m1 = tau < T
    m2 = (tau >= T) & (tau < T + Tc)
    m3 = tau >= T + Tc
    a = acc(tau[m1])
    x[m1], xd[m1], xdd[m1], xddd[m1] = a
    x[m2] = v * T / 2 + v * (tau[m2] - T)
    xd[m2] = v
    tp = tau[m3] - (T + Tc)
    a = acc(tp)
    x[m3] = v * T / 2 + v * Tc + v * tp - a[0]
    xd[m3] = v - a[1]
    xdd[m3] = -a[2]
    xddd[m3] = -a[3]
    return x, xd, xdd, xddd


class Profile:
    def __init__(self):
        self.segs = []
        self.t = 0.0
        self.s = 0.0
        self.al = 0.0

    def stand(self, dur):
        self.segs.append(dict(kind='stand', ta=self.t, tb=self.t + dur, s=self.s, al=self.al))
        self.t += dur

    def move(self, s_to, v, T):
        D = s_to - self.s
        dur = abs(D) / v + T
        self.segs.append(dict(kind='move', ta=self.t, tb=self.t + dur, s=self.s, al=self.al,
                              D=abs(D), sign=math.copysign(1.0, D), v=v, T=T))
        self.t += dur
        self.s = s_to

    def turn(self, dal, rate, T):
        dur = abs(dal) / rate + T
        self.segs.append(dict(kind='turn', ta=self.t, tb=self.t + dur, s=self.s, al=self.al,
                              D=abs(dal), sign=math.copysign(1.0, dal), v=rate, T=T))
        self.t += dur
        self.al += dal

    @property
    def duration(self):
        return self.t

    def eval(self, t):
        t = np.asarray(t, float)
        starts = np.array([sg['ta'] for sg in self.segs])
        idx = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, len(self.segs) - 1)
        out = {k: np.zeros_like(t) for k in ('s', 'sd', 'sdd', 'sddd', 'al', 'ald', 'aldd', 'alddd')}
        for i, sg in enumerate(self.segs):
            m = idx == i
            if not np.any(m):
                continue
            out['s'][m] = sg['s']
            out['al'][m] = sg['al']
            if sg['kind'] == 'stand':
                continue
            x, xd, xdd, xddd = ramp_eval(t[m] - sg['ta'], sg['D'], sg['v'], sg['T'])
            sgn = sg['sign']
            if sg['kind'] == 'move':
                out['s'][m] += sgn * x
                out['sd'][m] = sgn * xd
                out['sdd'][m] = sgn * xdd
                out['sddd'][m] = sgn * xddd
            else:
                out['al'][m] += sgn * x
                out['ald'][m] = sgn * xd
                out['aldd'][m] = sgn * xdd
                out['alddd'][m] = sgn * xddd
        return out


class Traj:
    def __init__(self, path, prof):
        self.path, self.prof = path, prof

    def eval(self, t):
        P = self.prof.eval(t)
        g = self.path.geom(P['s'])
        sd, sdd = P['sd'], P['sdd']
        psi, kap, h1, h2 = g['psi'], g['kap'], g['h1'], g['h2']
        th, phi = g['theta'], g['phi']
        Cp = np.stack([np.cos(psi), np.sin(psi), h1], -1)
        Cpp = np.stack([-np.sin(psi) * kap, np.cos(psi) * kap, h2], -1)
        out = dict(P)
        out['p'] = g['pos']
        out['v'] = Cp * sd[..., None]
        out['a'] = Cpp * (sd * sd)[..., None] + Cp * sdd[..., None]
        Ral = rotz(P['al'])
        out['R'] = mm(mm(mm(rotz(psi), roty(th)), rotx(phi)), Ral)
        psid, thd, phid = kap * sd, g['thp'] * sd, g['phi1'] * sd
        wp = np.stack([phid - psid * np.sin(th),
                       thd * np.cos(phi) + psid * np.cos(th) * np.sin(phi),
                       -thd * np.sin(phi) + psid * np.cos(th) * np.cos(phi)], -1)
        w = mtv(Ral, wp)
        w[..., 2] += P['ald']
        out['w'] = w
        out['speed'] = np.abs(sd) * np.sqrt(1.0 + h1 * h1)
        return out

    def wdot(self, t, h=1e-3):
        w = [self.eval(t + k * h)['w'] for k in (-2, -1, 1, 2)]
        return (w[0] - 8 * w[1] + 8 * w[2] - w[3]) / (12 * h)


# ----------------------------------------------------------------------------------------
# scenarios
# ----------------------------------------------------------------------------------------


def build_scenario(name, rng):
    if name == 'loop':
        # rounded rectangle with 180-deg rotational symmetry -> closes exactly.
        R = 5.0
        Lt = 3.0
        Lc = (math.pi / 2) / (1 / R) - Lt
        corner_len = Lc + 2 * Lt
        half_items = [(4.0, 2.0, 1.5, 0.08), (10.0, 2.0, 1.5, -0.08),      # gentle S-bend
                      (19.0, Lt, Lc, 1 / R)]                               # corner 1
        c2 = 19.0 + corner_len + 11.8
        half_items.append((c2, Lt, Lc, 1 / R))                             # corner 2
        H = c2 + corner_len
        L = 2 * H
        items = half_items + [(a + H, lt, lc, k) for a, lt, lc, k in half_items]
        height = SineSum([(0.7, 2 * math.pi / L, 0.0), (0.3, 4 * math.pi / L, 0.8)], zero_at0=True)
        roll = SineSum([(0.015, 6 * math.pi / L, 0.3), (0.010, 16 * math.pi / L, 1.1)], zero_at0=False)
        path = Path(Bumps(items), 25.0 * DEG, height, roll, 0.0, L, period=L)
        prof = Profile()
        v = 0.5
        T = 2 * v / 0.4
        s_mid = 55.5
        prof.stand(5.0)
        prof.move(s_mid, v, T)
        t_mid = prof.t
        prof.stand(8.0)
        prof.move(L, v, T)
        prof.stand(5.0)
        tun = dict(s_lo=-12.0, s_hi=L + 12.0, periodic=True, L=L, endwalls=[])
        j = lambda sc: float(rng.uniform(-sc, sc))
        persons = [
            dict(t_start=35.0 + j(3), s0=30.0, dir=-1, u=1.0 + j(0.15), dur=21.0),
            dict(t_start=t_mid - 1.5 + j(1), s0=s_mid - 8.0, dir=1, u=-1.0 + j(0.15), dur=14.0),
            dict(t_start=172.0 + j(3), s0=70.0, dir=1, u=0.9 + j(0.15), dur=28.0),
        ]
        meta = dict(shape='rounded rectangle (180-deg symmetric), 4 corners R=5 m with clothoid-like '
                          'transitions, two gentle S-bends', horizontal_length=L, corner_radius=R,
                    cruise_speed=v, s_mid_stop=s_mid)
        return path, prof, tun, persons, meta
    if name == 'slope':
        Gr = math.tan(12.5 * DEG)
        height = GradeRamp(Gr, 4.0, 5.0, 82.0, 5.0)
        items = [(20.0, 4.0, 3.0, 0.03), (45.0, 4.0, 3.0, -0.03), (65.0, 4.0, 4.0, 0.02)]
        roll = SineSum([(0.02, 2 * math.pi / 31.0, 0.4), (0.008, 2 * math.pi / 9.7, 2.0)], zero_at0=False)
        s_top = 91.0
        s_end = 97.0
        path = Path(Bumps(items), -40.0 * DEG, height, roll, -14.0, s_end + 2.0)
        prof = Profile()
        v = 0.6
        T = 2 * v / 0.4
        prof.stand(5.0)
        prof.move(s_top, v, T)
        t_top = prof.t
        prof.stand(4.0)
        prof.turn(math.pi, 0.3, 2.0)
        prof.stand(4.0)
        t_down = prof.t
        prof.move(0.0, v, T)
        prof.stand(5.0)
        tun = dict(s_lo=-12.0, s_hi=s_end, periodic=False, L=None, endwalls=[-12.0, s_end])
        j = lambda sc: float(rng.uniform(-sc, sc))
        persons = [
            dict(t_start=35.0 + j(3), s0=60.0, dir=-1, u=1.0 + j(0.15), dur=48.0),
            dict(t_start=t_top + 1.0 + j(0.5), s0=95.0, dir=-1, u=-1.1 + j(0.1), dur=22.0),
            dict(t_start=t_down + 45.0 + j(3), s0=10.0, dir=1, u=0.9 + j(0.15), dur=30.0),
        ]
        meta = dict(shape='straight-ish ramp, 12.5 deg grade over ~80 m, flat landing, in-place '
                          '180-deg turn at the top, return down', grade_deg=12.5, s_top=s_top,
                    cruise_speed=v, height_gain=float(height.f(np.array(s_top))))
        return path, prof, tun, persons, meta
    raise ValueError(name)


# ----------------------------------------------------------------------------------------
# tunnel
# ----------------------------------------------------------------------------------------


class Tunnel:
    A = 2.0          # half width
    B = 1.75         # half height (3.5 m tall)
    FLOOR = -0.12    # floor height in base_link-height tube coordinates
    WC = FLOOR + B
    N_LOW, N_UP = 6.0, 2.5

    def __init__(self, path, cfg, rng):
        self.path = path
        self.cfg = cfg
        self.periodic = cfg['periodic']
        self.L = cfg['L']
        self.s_lo, self.s_hi = cfg['s_lo'], cfg['s_hi']
        self._make_rough(rng)
        self._make_table()
        self._make_objects(rng)

    # --- cross-section
    def r_nom(self, beta):
        c = np.abs(np.cos(beta))
        s = np.abs(np.sin(beta))
        n = np.where(np.sin(beta) < 0, self.N_LOW, self.N_UP)
        return 1.0 / ((c / self.A) ** n + (s / self.B) ** n) ** (1.0 / n)

    def _make_rough(self, rng):
        if self.periodic:
            self.g_lo, length = 0.0, self.L
        else:
            self.g_lo, length = self.s_lo - 1.0, (self.s_hi - self.s_lo) + 2.0
        self.g_ns = int(math.ceil(length / 0.05))
        self.g_ds = length / self.g_ns
        self.g_nb = 256
        sg = self.g_lo + self.g_ds * np.arange(self.g_ns + 1)
        bg = 2 * np.pi * np.arange(self.g_nb) / self.g_nb
        M = 90
        lam = np.exp(rng.uniform(math.log(0.5), math.log(12.0), M))
        if self.periodic:
            ncyc = np.maximum(1, np.round(self.L / lam))
            ks = 2 * np.pi * ncyc / self.L
        else:
            ks = 2 * np.pi / lam
        mm_ = rng.integers(0, 24, M)
        ph = rng.uniform(0, 2 * np.pi, M)
        kb = mm_ / 1.9                      # circumferential wavenumber (1/m, radius ~1.9 m)
        amp = rng.normal(0, 1, M) * (ks ** 2 + kb ** 2 + 0.3) ** (-0.55)
        Cs = np.cos(np.outer(sg, ks) + ph) * amp
        Ss = np.sin(np.outer(sg, ks) + ph) * amp
        field = Cs @ np.cos(np.outer(mm_, bg)) - Ss @ np.sin(np.outer(mm_, bg))
        env = 1.0 - 0.72 * S5((-np.sin(bg) - 0.75) / 0.2)      # floor much smoother
        field = field / np.sqrt(np.mean(field ** 2)) * 0.075
        self.grid = field * env[None, :]
        if self.periodic:
            self.grid[-1] = self.grid[0]

    def rough(self, s, beta):
        if self.periodic:
            s = np.mod(s, self.L)
        x = np.clip((s - self.g_lo) / self.g_ds, 0, self.g_ns - 1e-9)
        i = np.floor(x).astype(int)
        fx = x - i
        y = np.mod(beta, 2 * np.pi) / (2 * np.pi) * self.g_nb
        j = np.floor(y).astype(int) % self.g_nb
        fy = y - np.floor(y)
        j1 = (j + 1) % self.g_nb
        G = self.grid
        return ((1 - fx) * ((1 - fy) * G[i, j] + fy * G[i, j1]) + fx * ((1 - fy) * G[i + 1, j] + fy * G[i + 1, j1]))

    def surf_uw(self, s, beta):
        r = self.r_nom(beta) + self.rough(s, beta)
        return r * np.cos(beta), self.WC + r * np.sin(beta)

    # --- tube table for fast projection
    def _make_table(self):
        if self.periodic:
            lo, hi = 0.0, self.L
        else:
            lo, hi = self.s_lo - 2.0, self.s_hi + 2.0
        n = int(math.ceil((hi - lo) / 0.02))
        self.t_lo, self.t_ds, self.t_n = lo, (hi - lo) / n, n
        s = lo + self.t_ds * np.arange(n + 1)
        C, R, g = self.path.frame(s)
        Cs = np.stack([np.cos(g['psi']), np.sin(g['psi']), g['h1']], -1)
        T = R[..., :, 0]
        eps = 1e-4
        _, Rp, _ = self.path.frame(s + eps)
        _, Rm, _ = self.path.frame(s - eps)
        dT = (Rp[..., :, 0] - Rm[..., :, 0]) / (2 * eps)
        self.tab = np.concatenate([C, Cs, T, R[..., :, 1], R[..., :, 2], dT], 1)

    def lookup(self, s):
        if self.periodic:
            s = np.mod(s, self.L)
        x = np.clip((s - self.t_lo) / self.t_ds, 0, self.t_n - 1e-9)
        i = np.floor(x).astype(int)
        f = (x - i)[..., None]
        v = self.tab[i] * (1 - f) + self.tab[i + 1] * f
        return v[..., 0:3], v[..., 3:6], v[..., 6:9], v[..., 9:12], v[..., 12:15], v[..., 15:18]

    def project(self, Q, s0):
        C, Cs, T, N, U, dT = self.lookup(s0)
        s = s0 + np.sum((Q - C) * T, -1) / np.sum(Cs * T, -1)
        for _ in range(3):
            C, Cs, T, N, U, dT = self.lookup(s)
            d = Q - C
            f = np.sum(d * T, -1)
            fp = -np.sum(Cs * T, -1) + np.sum(d * dT, -1)
            s = s - f / fp
        C, Cs, T, N, U, dT = self.lookup(s)
        d = Q - C
        return s, np.sum(d * N, -1), np.sum(d * U, -1)

    def to_world(self, s, u, w):
        C, R, _ = self.path.frame(s)
        return C + R[..., :, 1] * u[..., None] + R[..., :, 2] * w[..., None], R

    # --- obstacles (boxes against the walls, pillars), defined in tube coordinates
    def _make_objects(self, rng):
        lo = 0.0 if self.periodic else self.s_lo + 2.0
        hi = self.L if self.periodic else self.s_hi - 2.0
        boxes, pillars = [], []
        s = lo + rng.uniform(2, 8)
        while s < hi - 1.5:
            if rng.random() < 0.78:
                side = rng.choice([-1.0, 1.0])
                l, dep, hgt = rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.7), rng.uniform(0.3, 1.1)
                ui = self.A - 0.08 - dep
                boxes.append(dict(s0=s - l / 2, s1=s + l / 2, u0=ui if side > 0 else -(self.A - 0.08),
                                  u1=(self.A - 0.08) if side > 0 else -ui, w0=self.FLOOR, w1=self.FLOOR + hgt,
                                  side=side))
            else:
                side = rng.choice([-1.0, 1.0])
                rp = rng.uniform(0.15, 0.25)
                pillars.append(dict(s=s, u=side * (self.A - 0.1 - rp), r=rp, w1=self.WC + 0.9))
            s += rng.uniform(5.0, 12.0)
        self.boxes, self.pillars = boxes, pillars

    def in_objects(self, s, u, w, shrink=0.02):
        if self.periodic:
            s = np.mod(s, self.L)
        hit = np.zeros(s.shape, bool)
        for b in self.boxes:
            hit |= ((s > b['s0'] + shrink) & (s < b['s1'] - shrink) & (u > b['u0'] + shrink) & (u < b['u1'] - shrink)
                    & (w < b['w1'] - shrink))
        for p in self.pillars:
            hit |= ((s - p['s']) ** 2 + (u - p['u']) ** 2 < (p['r'] - shrink) ** 2) & (w < p['w1'])
        return hit

    def inside(self, Q, s0, margin=0.01):
        s, u, w = self.project(Q, s0)
        wr = w - self.WC
        beta = np.arctan2(wr, u)
        rho = np.hypot(u, wr)
        ok = rho < self.r_nom(beta) + self.rough(s, beta) - margin
        if not self.periodic:
            ok &= (s > self.s_lo + 0.02) & (s < self.s_hi - 0.02)
        ok &= ~self.in_objects(s, u, w)
        return ok

    # --- scatterers
    def scatterers(self, rng, spacing=0.12):
        bfine = np.linspace(-np.pi, np.pi, 4001)
        u, w = self.r_nom(bfine) * np.cos(bfine), self.WC + self.r_nom(bfine) * np.sin(bfine)
        arc = np.concatenate([[0], np.cumsum(np.hypot(np.diff(u), np.diff(w)))])
        perim = arc[-1]
        self.perimeter = float(perim)
        lo = 0.0 if self.periodic else self.s_lo
        hi = self.L if self.periodic else self.s_hi
        nsl = int((hi - lo) / spacing)
        npr = int(perim / spacing)
        S = lo + spacing * (np.arange(nsl)[:, None] + rng.random((nsl, npr)))
        A = spacing * (np.arange(npr)[None, :] + rng.random((nsl, npr)))
        Bt = np.interp(A, arc, bfine)
        S, Bt = S.ravel(), Bt.ravel()
        P = self._surf_world(S, Bt)
        e1, e2 = 0.01, 0.004
        dPs = self._surf_world(S + e1, Bt) - self._surf_world(S - e1, Bt)
        dPb = self._surf_world(S, Bt + e2) - self._surf_world(S, Bt - e2)
        nrm = np.cross(dPs, dPb)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        Cc, Rc = self.to_world(S, np.zeros_like(S), np.full_like(S, self.WC))
        flip = np.sum(nrm * (Cc - P), 1) < 0
        nrm[flip] *= -1
        rcs = rng.lognormal(0.0, 0.9, S.size)
        strong = rng.random(S.size) < 0.03
        rcs[strong] *= 6.0
        kind = np.zeros(S.size, np.int8)
        parts = [(S, P, nrm, rcs, kind)]
        # end walls (slope): discs at s = const
        for se in self.cfg['endwalls']:
            uu, ww = np.meshgrid(np.arange(-self.A, self.A, spacing), np.arange(self.FLOOR, self.FLOOR + 2 * self.B, spacing))
            uu = uu.ravel() + rng.uniform(0, spacing, uu.size)
            ww = ww.ravel() + rng.uniform(0, spacing, ww.size)
            bb = np.arctan2(ww - self.WC, uu)
            m = np.hypot(uu, ww - self.WC) < self.r_nom(bb) - 0.02
            uu, ww = uu[m], ww[m]
            ss = np.full(uu.shape, se) + rng.normal(0, 0.05, uu.size)
            Pe, Re = self.to_world(ss, uu, ww)
            sgn = -1.0 if se > 0 else 1.0
            ne = Re[..., :, 0] * sgn
            parts.append((ss, Pe, ne, rng.lognormal(0.0, 0.9, uu.size), np.full(uu.size, 1, np.int8)))
        # boxes
        for b in self.boxes:
            faces = []
            sp = 0.09
            ss_, uu_ = np.meshgrid(np.arange(b['s0'], b['s1'], sp), np.arange(b['u0'], b['u1'], sp))
            faces.append((ss_.ravel(), uu_.ravel(), np.full(ss_.size, b['w1']), (0, 0, 1)))
            ui = b['u0'] if b['side'] > 0 else b['u1']
            ss_, ww_ = np.meshgrid(np.arange(b['s0'], b['s1'], sp), np.arange(b['w0'], b['w1'], sp))
            faces.append((ss_.ravel(), np.full(ss_.size, ui), ww_.ravel(), (0, -b['side'], 0)))
            for sv, nsg in ((b['s0'], -1.0), (b['s1'], 1.0)):
                uu_, ww_ = np.meshgrid(np.arange(b['u0'], b['u1'], sp), np.arange(b['w0'], b['w1'], sp))
                faces.append((np.full(uu_.size, sv), uu_.ravel(), ww_.ravel(), (nsg, 0, 0)))
            for ss, uu, ww, nt in faces:
                Pb, Rb = self.to_world(ss, uu, ww)
                nb = Rb[..., :, 0] * nt[0] + Rb[..., :, 1] * nt[1] + Rb[..., :, 2] * nt[2]
                parts.append((ss, Pb, nb, rng.lognormal(0.7, 0.8, ss.size), np.full(ss.size, 2, np.int8)))
        for p in self.pillars:
            na = max(8, int(2 * np.pi * p['r'] / 0.08))
            ang = 2 * np.pi * (np.arange(na) + 0.5) / na
            hh = np.arange(self.FLOOR, p['w1'], 0.1)
            A_, H_ = np.meshgrid(ang, hh)
            A_, H_ = A_.ravel(), H_.ravel()
            ss = p['s'] + p['r'] * np.cos(A_)
            uu = p['u'] + p['r'] * np.sin(A_)
            Pp, Rp = self.to_world(ss, uu, H_)
            npl = Rp[..., :, 0] * np.cos(A_)[:, None] + Rp[..., :, 1] * np.sin(A_)[:, None]
            parts.append((ss, Pp, npl, rng.lognormal(0.7, 0.8, ss.size), np.full(ss.size, 3, np.int8)))
        S = np.concatenate([q[0] for q in parts])
        P = np.concatenate([q[1] for q in parts])
        Nn = np.concatenate([q[2] for q in parts])
        Rc = np.concatenate([q[3] for q in parts])
        K = np.concatenate([q[4] for q in parts])
        if self.periodic:
            S = np.mod(S, self.L)
            a = S > self.L - 12.5
            b = S < 12.5
            S = np.concatenate([S, S[a] - self.L, S[b] + self.L])
            P = np.concatenate([P, P[a], P[b]])
            Nn = np.concatenate([Nn, Nn[a], Nn[b]])
            Rc = np.concatenate([Rc, Rc[a], Rc[b]])
            K = np.concatenate([K, K[a], K[b]])
        o = np.argsort(S, kind='stable')
        return dict(s=S[o], pos=P[o], nrm=Nn[o], rcs=Rc[o], kind=K[o])

    def _surf_world(self, s, beta):
        u, w = self.surf_uw(s, beta)
        P, _ = self.to_world(s, u, w)
        return P


# ----------------------------------------------------------------------------------------
# rig
# ----------------------------------------------------------------------------------------

RADARS = [  # name, translation in base_link, yaw (deg), pitch-up (deg)
    ('front',    (0.305,  0.000, 0.300),   0.0,  0.0),
    ('left',     (0.010,  0.255, 0.300),  90.0,  0.0),
    ('rear',     (-0.300, -0.005, 0.300), 180.0,  0.0),
    ('right',    (0.010, -0.255, 0.300), -90.0,  0.0),
    ('front_up', (0.200,  0.060, 0.420),   0.0, 45.0),
    ('rear_up',  (-0.190, -0.060, 0.420), 180.0, 45.0),
]
IMU_T = np.array([0.050, -0.030, 0.180])
IMU_R = rotz(-90.0 * DEG)


def radar_extrinsics():
    out = []
    for name, t, yaw, up in RADARS:
        R = mm(rotz(yaw * DEG), roty(-up * DEG))
        out.append(dict(name=name, frame='radar_' + name, t=np.array(t), R=R))
    return out


IMU_PROFILES = {
    # noise densities from the paper's IMU table (mrio-paper.tex, Table "IMU Specifications")
    'pixhawk': dict(acc_nd=100e-6 * GRAV,                 # 100 ug/sqrt(Hz)
                    gyr_nd=4e-3 * DEG,                    # 4 mdps/sqrt(Hz)
                    acc_on=(0.05, 0.10), acc_drift=(0.15, 0.40), acc_tau=(60.0, 180.0), acc_rw=2.0e-4,
                    gyr_on=(0.1 * DEG, 0.5 * DEG), gyr_rw=1.0e-5,
                    tilt_amp=(0.40, 0.25, 0.12), tilt_off=0.30, yaw_off=1.5, yaw_drift=(0.5, 1.5),
                    yaw_rw=0.01, acc_coupling=0.30, cov_rp=0.6, cov_y=3.0, vib=1.0),
    'vn100': dict(acc_nd=0.14e-3 * GRAV,                  # 0.14 mg/sqrt(Hz)
                  gyr_nd=0.0035 * DEG,                    # 0.0035 deg/sqrt(s)
                  acc_on=(0.01, 0.02), acc_drift=(0.003, 0.008), acc_tau=(60.0, 180.0), acc_rw=3.0e-5,
                  gyr_on=(0.005 * DEG, 0.03 * DEG), gyr_rw=2.0e-6,
                  tilt_amp=(0.15, 0.10, 0.05), tilt_off=0.1, yaw_off=0.5, yaw_drift=(0.1, 0.4),
                  yaw_rw=0.004, acc_coupling=0.10, cov_rp=0.3, cov_y=2.0, vib=0.8),
}


# ----------------------------------------------------------------------------------------
# IMU simulation
# ----------------------------------------------------------------------------------------


def simulate_imu(traj, dur, prof_name, rng, gyro_walk=None):
    P = dict(IMU_PROFILES[prof_name])
    if gyro_walk is not None:
        P['gyr_rw'] = gyro_walk
    N = int(math.floor(dur * IMU_RATE + 1e-9)) + 1
    t = np.arange(N) / IMU_RATE
    st = traj.eval(t)
    wd = traj.wdot(t)
    Rwb, a, w = st['R'], st['a'], st['w']
    # --- vibration: physical oscillation of the IMU on its mount (displacement d(t) in base frame
    #     of ~1e-5 m and rotation of ~5e-5 rad), amplitude ~ speed^2; exactly differentiated.
    vmax = 0.6
    e = (st['sd'] ** 2 + (0.3 * st['ald']) ** 2) / vmax ** 2
    e1 = 2 * (st['sd'] * st['sdd'] + 0.09 * st['ald'] * st['aldd']) / vmax ** 2
    e2 = 2 * (st['sdd'] ** 2 + st['sd'] * st['sddd'] + 0.09 * (st['aldd'] ** 2 + st['ald'] * st['alddd'])) / vmax ** 2
    vib_amp = np.array([[0.10, 0.06, 0.05], [0.09, 0.07, 0.04], [0.22, 0.12, 0.08]]) * P['vib']   # m/s^2
    vib_f = rng.uniform([14, 24, 38], [20, 32, 60], size=(3, 3))
    vib_ph = rng.uniform(0, 2 * np.pi, (3, 3))
    rot_amp = np.array([0.006, 0.006, 0.003]) * P['vib']       # rad/s angular-rate amplitude
    rot_f = rng.uniform(16, 40, 3)
    rot_ph = rng.uniform(0, 2 * np.pi, 3)
    d = np.zeros((N, 3))
    dd = np.zeros((N, 3))
    ddd = np.zeros((N, 3))
    for ax in range(3):
        for k in range(3):
            Om = 2 * np.pi * vib_f[ax, k]
            D = vib_amp[ax, k] / Om ** 2
            sn, cs = np.sin(Om * t + vib_ph[ax, k]), np.cos(Om * t + vib_ph[ax, k])
            d[:, ax] += D * e * sn
            dd[:, ax] += D * (e1 * sn + e * Om * cs)
            ddd[:, ax] += D * (e2 * sn + 2 * e1 * Om * cs - e * Om * Om * sn)
    thv = np.zeros((N, 3))
    thvd = np.zeros((N, 3))
    for ax in range(3):
        Om = 2 * np.pi * rot_f[ax]
        Th = rot_amp[ax] / Om
        sn, cs = np.sin(Om * t + rot_ph[ax]), np.cos(Om * t + rot_ph[ax])
        thv[:, ax] = Th * e * sn
        thvd[:, ax] = Th * (e1 * sn + e * Om * cs)
    Lb = IMU_T[None, :] + d
    acc_body = np.cross(wd, Lb) + np.cross(w, np.cross(w, Lb)) + 2 * np.cross(w, dd) + ddd
    a_imu = a + mv(Rwb, acc_body)
    Rv = expso3(thv)
    Rwi_nom = mm(Rwb, IMU_R)
    Rwi = mm(Rwi_nom, Rv)
    f_true = mtv(Rwi, a_imu + np.array([0.0, 0.0, GRAV]))
    w_true = mtv(Rv, mtv(IMU_R, w)) + thvd - 0.5 * np.cross(thv, thvd)
    # --- biases
    sgn = lambda n: rng.choice([-1.0, 1.0], n)
    ba_on = sgn(3) * rng.uniform(*P['acc_on'], 3)
    ba_D = sgn(3) * rng.uniform(*P['acc_drift'], 3)
    ba_tau = rng.uniform(*P['acc_tau'], 3)
    dt = 1.0 / IMU_RATE
    ba_rw = np.cumsum(rng.normal(0, P['acc_rw'] * math.sqrt(dt), (N, 3)), 0)
    ba = ba_on + ba_D * (1 - np.exp(-t[:, None] / ba_tau)) + ba_rw
    bg_on = sgn(3) * rng.uniform(*P['gyr_on'], 3)
    bg = bg_on + np.cumsum(rng.normal(0, P['gyr_rw'] * math.sqrt(dt), (N, 3)), 0)
    sa = P['acc_nd'] * math.sqrt(IMU_RATE)
    sg = P['gyr_nd'] * math.sqrt(IMU_RATE)
    acc_m = f_true + ba + rng.normal(0, sa, (N, 3))
    gyr_m = w_true + bg + rng.normal(0, sg, (N, 3))
    # --- AHRS orientation: world-frame tilt/yaw error applied to the true IMU attitude
    ex = np.zeros((N, 3))
    for ax in range(2):
        ex[:, ax] = rng.uniform(-P['tilt_off'], P['tilt_off']) * DEG
        for A in P['tilt_amp']:
            ex[:, ax] += A * DEG * np.sin(2 * np.pi * t / rng.uniform(20, 150) + rng.uniform(0, 2 * np.pi))
    ah = a.copy()
    ah[:, 2] = 0
    ex[:, :2] += P['acc_coupling'] * np.stack([-ah[:, 1], ah[:, 0]], 1) / GRAV
    ex[:, :2] += rng.normal(0, 0.02 * DEG, (N, 2))
    yaw_rate = rng.choice([-1.0, 1.0]) * rng.uniform(*P['yaw_drift']) * DEG / 60.0
    ex[:, 2] = (rng.normal(0, P['yaw_off']) * DEG + yaw_rate * t
                + np.cumsum(rng.normal(0, P['yaw_rw'] * DEG * math.sqrt(dt), N)))
    R_ahrs = mm(expso3(ex), Rwi_nom)
    q_ahrs = continuous_quats(mat2quat(R_ahrs))
    vib_var = (vib_amp ** 2).sum(1) / 2
    cov = dict(ori=[(P['cov_rp'] * DEG) ** 2, (P['cov_rp'] * DEG) ** 2, (P['cov_y'] * DEG) ** 2],
               gyr=[sg ** 2] * 3, acc=list(sa ** 2 + vib_var[[0, 1, 2]]))
    # vib_var is per base axis; IMU x/y swap with the -90 deg mount
    cov['acc'] = [sa ** 2 + vib_var[1], sa ** 2 + vib_var[0], sa ** 2 + vib_var[2]]
    k1 = np.arange(0, N, int(IMU_RATE))
    info = dict(
        profile=prof_name,
        accel_noise_density=P['acc_nd'], gyro_noise_density=P['gyr_nd'],
        accel_noise_std_per_sample=sa, gyro_noise_std_per_sample=sg,
        accel_bias_random_walk=P['acc_rw'], gyro_bias_random_walk=P['gyr_rw'],
        accel_turn_on_bias=ba_on.tolist(), accel_temp_drift_amplitude=ba_D.tolist(),
        accel_temp_drift_tau=ba_tau.tolist(),
        accel_bias_model='b_a(t) = on + D*(1-exp(-t/tau)) + random walk (per IMU axis)',
        gyro_turn_on_bias=bg_on.tolist(), gyro_bias_model='b_g(t) = on + random walk',
        vibration=dict(kind='physical IMU-mount oscillation (bounded displacement/rotation, exactly '
                            'differentiated), amplitude scales with speed^2',
                       accel_amplitude_base_axes=vib_amp.tolist(), freq_hz=vib_f.tolist(),
                       rot_rate_amplitude=rot_amp.tolist(), rot_freq_hz=rot_f.tolist()),
        ahrs=dict(tilt_error='constant offset + 3 sinusoids (20-150 s) + accel coupling',
                  yaw_rate_deg_per_min=yaw_rate / DEG * 60.0, yaw_offset_deg=float(ex[0, 2] / DEG),
                  tilt_error_rms_deg=float(np.sqrt(np.mean(ex[:, :2] ** 2)) / DEG),
                  tilt_error_max_deg=float(np.max(np.abs(ex[:, :2])) / DEG),
                  yaw_error_final_deg=float(ex[-1, 2] / DEG)),
        covariances=cov,
        bias_history=dict(t_rel=t[k1].tolist(),
                          stamp=[T0_SEC + x for x in t[k1].tolist()],
                          accel=ba[k1].tolist(), gyro=bg[k1].tolist()),
    )
    return dict(t=t, acc=acc_m, gyr=gyr_m, q=q_ahrs, f_true=f_true, w_true=w_true, Rwi=Rwi,
                Lb=Lb, dd=dd, st=st, ba=ba, bg=bg, cov=cov, info=info)


# ----------------------------------------------------------------------------------------
# radar simulation
# ----------------------------------------------------------------------------------------

RP = dict(fov=60.0 * DEG, rmin=0.3, rmax=10.0, win=11.0, K=600, M=36, nmax=24, cdet=0.0085,
          sig_r=0.03, sig_az=1.5 * DEG, sig_el=4.0 * DEG, sig_d=0.03,
          ghost_rate=0.085, fa_rate=0.12, person_rate=3.0)
LABELS = ['static', 'mirror', 'single_bounce', 'random_range', 'false_alarm', 'person']


def person_state(pp, t, tun, traj_L):
    s = pp['s0'] + pp['dir'] * 1.2 * (t - pp['t_start'])
    u = np.full_like(s, pp['u'])
    w = np.full_like(s, Tunnel.FLOOR + 0.9)
    P, _ = tun.to_world(s, u, w)
    h = 1e-3
    sp = s + pp['dir'] * 1.2 * h
    sm = s - pp['dir'] * 1.2 * h
    Pp, _ = tun.to_world(sp, u, w)
    Pm, _ = tun.to_world(sm, u, w)
    return s, P, (Pp - Pm) / (2 * h)


def radar_chunk(tf, ex, traj, tun, sc, persons, rng, clutter_on):
    F = tf.size
    st = traj.eval(tf)
    Rwb, p = st['R'], st['p']
    o = p + mv(Rwb, ex['t'])
    Rwr = mm(Rwb, ex['R'])
    vb = mtv(Rwb, st['v'])
    vr = mtv(ex['R'], vb + np.cross(st['w'], ex['t']))
    vo = mv(Rwr, vr)
    s_r = st['s']
    i0 = np.searchsorted(sc['s'], s_r - RP['win'])
    i1 = np.searchsorted(sc['s'], s_r + RP['win'])
    cnt = np.maximum(i1 - i0, 1)
    K, M = RP['K'], RP['M']
    picks = np.minimum(i0[:, None] + (rng.random((F, K)) * cnt[:, None]).astype(int), sc['s'].size - 1)
    Pw = sc['pos'][picks]
    nw = sc['nrm'][picks]
    rc = sc['rcs'][picks]
    d = Pw - o[:, None, :]
    q = np.einsum('fji,fkj->fki', Rwr, d)
    r = np.linalg.norm(q, axis=-1)
    az = np.arctan2(q[..., 1], q[..., 0])
    el = np.arcsin(np.clip(q[..., 2] / r, -1, 1))
    cinc = -np.sum(nw * d, -1) / r
    valid = (r > RP['rmin']) & (r < RP['rmax']) & (np.abs(az) < RP['fov']) & (np.abs(el) < RP['fov']) & (cinc > 0.02)
    gain = np.where(valid, np.abs(np.cos(az) * np.cos(el)) ** 1.2, 0.0)
    wgt = np.where(valid, gain * (0.15 + cinc) * rc / (1.0 + (r / 3.5) ** 3), 0.0)
    Sf = (i1 - i0) / K * wgt.sum(1)
    lam = RP['cdet'] * Sf * rng.gamma(3.0, 1.0 / 3.0, F)
    Nf = np.minimum(rng.poisson(lam), RP['nmax'])
    with np.errstate(divide='ignore'):
        key = np.where(wgt > 0, np.log(np.maximum(wgt, 1e-300)) - np.log(-np.log(rng.random((F, K)))), -np.inf)
    top = np.argpartition(-key, M - 1, axis=1)[:, :M]
    ktop = np.take_along_axis(key, top, 1)
    order = np.argsort(-ktop, 1)
    top = np.take_along_axis(top, order, 1)
    ktop = np.take_along_axis(ktop, order, 1)
    cand = np.isfinite(ktop)
    dtop = np.take_along_axis(d, top[..., None], 1)
    fr = np.linspace(0.04, 0.96, 9)
    smp = o[:, None, None, :] + fr[None, None, :, None] * dtop[:, :, None, :]
    s0 = np.broadcast_to(s_r[:, None, None], smp.shape[:3])
    los = tun.inside(smp.reshape(-1, 3), s0.reshape(-1)).reshape(F, M, fr.size).all(-1)
    ok = cand & los
    keep = ok & (np.cumsum(ok, 1) <= Nf[:, None])
    fi, mi = np.nonzero(keep)
    gi = top[fi, mi]
    recs = []   # (frame, label, P_world, q_radar, dop_true, intensity_base)
    qt = q[fi, gi]
    rt = r[fi, gi]
    ut = qt / rt[:, None]
    dop = -np.sum(ut * vr[fi], 1)
    ib = 10 * np.log10(np.maximum(rc[fi, gi] * gain[fi, gi] * (0.15 + cinc[fi, gi]) / rt ** 2, 1e-6)) + 30.0
    recs.append((fi, np.zeros(fi.size, int), Pw[fi, gi], qt, dop, ib))
    # --- multipath ghosts
    nval = cand.sum(1)
    Gf = np.where(nval >= 2, rng.poisson(RP['ghost_rate'] * Nf), 0)
    gf = np.repeat(np.arange(F), Gf)
    if gf.size:
        j1 = (rng.random(gf.size) * nval[gf]).astype(int)
        j2 = (rng.random(gf.size) * nval[gf]).astype(int)
        tpt = Pw[gf, top[gf, j1]]
        pwl = Pw[gf, top[gf, j2]]
        nwl = nw[gf, top[gf, j2]]
        dist = np.sum((tpt - pwl) * nwl, 1)
        g = tpt - 2 * dist[:, None] * nwl
        og, vog = o[gf], vo[gf]
        ug = g - og
        rg = np.linalg.norm(ug, axis=1)
        ug /= rg[:, None]
        ut_ = tpt - og
        rtt = np.linalg.norm(ut_, axis=1)
        ut_ /= rtt[:, None]
        typ = rng.random(gf.size)
        lab = np.where(typ < 0.4, 1, np.where(typ < 0.75, 2, 3))
        Pg = np.where((lab == 1)[:, None], g, 0.0)
        dg = np.zeros(gf.size)
        m1 = lab == 1
        dg[m1] = -np.sum(ug[m1] * vog[m1], 1)
        m2 = lab == 2
        Rapp = 0.5 * (rtt + rg)
        Pg[m2] = og[m2] + Rapp[m2, None] * ug[m2]
        dg[m2] = 0.5 * (-np.sum(ut_[m2] * vog[m2], 1) - np.sum(ug[m2] * vog[m2], 1))
        m3 = lab == 3
        rr = rng.uniform(RP['rmin'], RP['rmax'], gf.size)
        Pg[m3] = og[m3] + rr[m3, None] * ut_[m3]
        dg[m3] = -np.sum(ut_[m3] * vog[m3], 1)
        good = (dist > 0.05) | m3
        qg = np.einsum('nji,nj->ni', Rwr[gf], Pg - og)
        rq = np.linalg.norm(qg, axis=1)
        azg = np.arctan2(qg[:, 1], qg[:, 0])
        elg = np.arcsin(np.clip(qg[:, 2] / np.maximum(rq, 1e-9), -1, 1))
        good &= (rq > RP['rmin']) & (rq < RP['rmax']) & (np.abs(azg) < RP['fov']) & (np.abs(elg) < RP['fov'])
        ibg = 10 * np.log10(1.0 / np.maximum(rq, 0.3) ** 2) + 24.0 + rng.normal(0, 3, gf.size)
        recs.append((gf[good], lab[good], Pg[good], qg[good], dg[good], ibg[good]))
    # --- false alarms (near-robot multipath clutter / noise), random Doppler
    Ff = rng.poisson(RP['fa_rate'], F)
    ff = np.repeat(np.arange(F), Ff)
    if ff.size:
        rr = np.where(rng.random(ff.size) < 0.7, rng.uniform(0.3, 1.8, ff.size), rng.uniform(0.3, 10.0, ff.size))
        a_ = rng.uniform(-RP['fov'], RP['fov'], ff.size)
        e_ = rng.uniform(-RP['fov'], RP['fov'], ff.size)
        qf = rr[:, None] * np.stack([np.cos(e_) * np.cos(a_), np.cos(e_) * np.sin(a_), np.sin(e_)], 1)
        Pf = o[ff] + mv(Rwr[ff], qf)
        df = rng.uniform(-1.2, 1.2, ff.size)
        recs.append((ff, np.full(ff.size, 4), Pf, qf, df, rng.uniform(5, 12, ff.size)))
    # --- walking people
    for pp in persons:
        act = (tf >= pp['t_start']) & (tf <= pp['t_start'] + pp['dur'])
        if not np.any(act):
            continue
        fa = np.nonzero(act)[0]
        sp, Pc, Vp = person_state(pp, tf[fa], tun, None)
        inb = np.ones(fa.size, bool) if tun.periodic else (sp > tun.s_lo + 0.5) & (sp < tun.s_hi - 0.5)
        dc = Pc - o[fa]
        rc_ = np.linalg.norm(dc, axis=1)
        qc = np.einsum('nji,nj->ni', Rwr[fa], dc)
        azc = np.arctan2(qc[:, 1], qc[:, 0])
        elc = np.arcsin(np.clip(qc[:, 2] / rc_, -1, 1))
        vis = inb & (rc_ > 0.5) & (rc_ < RP['rmax']) & (np.abs(azc) < RP['fov']) & (np.abs(elc) < RP['fov'])
        if not np.any(vis):
            continue
        fr2 = np.linspace(0.04, 0.9, 8)
        smp2 = o[fa][:, None, :] + fr2[None, :, None] * dc[:, None, :]
        los2 = tun.inside(smp2.reshape(-1, 3), np.repeat(s_r[fa], fr2.size)).reshape(-1, fr2.size).all(1)
        vis &= los2
        fa, Pc, Vp, dc, rc_ = fa[vis], Pc[vis], Vp[vis], dc[vis], rc_[vis]
        if fa.size == 0:
            continue
        npnt = np.minimum(rng.poisson(RP['person_rate'] / (1 + (rc_ / 5.0) ** 2)), 6)
        pf = np.repeat(np.arange(fa.size), npnt)
        if pf.size == 0:
            continue
        toward = -dc[pf] / rc_[pf, None]
        toward[:, 2] = 0
        toward /= np.maximum(np.linalg.norm(toward, axis=1, keepdims=True), 1e-9)
        lat = np.cross(np.array([0.0, 0.0, 1.0]), toward)
        Pp = (Pc[pf] + 0.22 * toward + rng.uniform(-0.15, 0.15, pf.size)[:, None] * lat
              + rng.uniform(-0.8, 0.8, pf.size)[:, None] * np.array([0.0, 0.0, 1.0]))
        fidx = fa[pf]
        dp = Pp - o[fidx]
        rp_ = np.linalg.norm(dp, axis=1)
        up = dp / rp_[:, None]
        dop_p = np.sum(up * (Vp[pf] - vo[fidx]), 1) + rng.normal(0, 0.2, pf.size)
        qp = np.einsum('nji,nj->ni', Rwr[fidx], dp)
        ibp = 10 * np.log10(1.0 / rp_ ** 2) + 30.0 + rng.normal(0, 2, pf.size)
        recs.append((fidx, np.full(pf.size, 5), Pp, qp, dop_p, ibp))
    # --- combine, measurement noise, quantisation, clutter removal
    fr_ = np.concatenate([x[0] for x in recs])
    lab = np.concatenate([x[1] for x in recs])
    Pw_ = np.concatenate([x[2] for x in recs])
    qn = np.concatenate([x[3] for x in recs])
    dt_ = np.concatenate([x[4] for x in recs])
    ib = np.concatenate([x[5] for x in recs])
    n = fr_.size
    rn = np.linalg.norm(qn, axis=1)
    azn = np.arctan2(qn[:, 1], qn[:, 0])
    eln = np.arcsin(np.clip(qn[:, 2] / np.maximum(rn, 1e-9), -1, 1))
    rm = np.maximum(rn + rng.normal(0, RP['sig_r'], n), 0.05)
    azm = azn + rng.normal(0, RP['sig_az'], n)
    elm = np.clip(eln + rng.normal(0, RP['sig_el'], n), -80 * DEG, 80 * DEG)
    qm = rm[:, None] * np.stack([np.cos(elm) * np.cos(azm), np.cos(elm) * np.sin(azm), np.sin(elm)], 1)
    dm = np.round((dt_ + rng.normal(0, RP['sig_d'], n)) / DOPPLER_STEP) * DOPPLER_STEP
    inten = np.clip(ib + rng.normal(0, 1.5, n), 5.0, 45.0)
    keepm = np.ones(n, bool)
    if clutter_on:
        keepm = (dm != 0.0) & (np.abs(dt_) >= 0.01)
    o_ = np.lexsort((rm, fr_))
    o_ = o_[keepm[o_]]
    return dict(frame=fr_[o_], label=lab[o_], P=Pw_[o_], q_true=qn[o_], dop_true=dt_[o_], q_meas=qm[o_],
                dop_meas=dm[o_], inten=inten[o_], n_cand=Nf, vr=vr, o=o, Rwr=Rwr)


def simulate_radars(traj, dur, tun, sc, persons, rng, clutter_on):
    exs = radar_extrinsics()
    out = []
    for ri, ex in enumerate(exs):
        phase = (ri * 100.0 / 6.0 + rng.uniform(0.0, 4.0)) / 1000.0
        nfr = int(math.floor((dur - 0.06 - phase) * RADAR_RATE)) + 1
        tf = phase + np.arange(nfr) / RADAR_RATE + np.clip(rng.normal(0, 0.0015, nfr), -0.004, 0.004)
        tf = tf[(tf > 0.01) & (tf < dur - 0.01)]
        tf.sort()
        res = []
        CH = 100
        for c0 in range(0, tf.size, CH):
            r = radar_chunk(tf[c0:c0 + CH], ex, traj, tun, sc, persons, rng, clutter_on)
            r['frame'] = r['frame'] + c0
            res.append(r)
        cat = {k: np.concatenate([r[k] for r in res]) for k in
               ('frame', 'label', 'P', 'q_true', 'dop_true', 'q_meas', 'dop_meas', 'inten', 'n_cand')}
        starts = np.searchsorted(cat['frame'], np.arange(tf.size + 1))
        out.append(dict(ex=ex, t=tf, phase=phase, pts=cat, starts=starts))
    return out


# ----------------------------------------------------------------------------------------
# bag writing
# ----------------------------------------------------------------------------------------


def to_ns(t_rel):
    return T0_NS + np.round(np.asarray(t_rel) * 1e9).astype(np.int64)


def write_bag(path_out, imu, gt, radars, rng):
    import rosbag
    import genpy
    from std_msgs.msg import Header
    from sensor_msgs.msg import Imu, PointCloud2, PointField
    from geometry_msgs.msg import PoseStamped, TransformStamped
    from tf2_msgs.msg import TFMessage

    def gtime(ns):
        ns = int(ns)
        return genpy.Time(ns // 1000000000, ns % 1000000000)

    ev_t, ev_k, ev_i = [], [], []
    imu_ns = to_ns(imu['t'])
    ev_t.append(imu_ns + rng.integers(1000000, 3000000, imu_ns.size))
    ev_k.append(np.full(imu_ns.size, 1))
    ev_i.append(np.arange(imu_ns.size))
    gt_ns = to_ns(gt['t'])
    ev_t.append(gt_ns + rng.integers(1000000, 2000000, gt_ns.size))
    ev_k.append(np.full(gt_ns.size, 2))
    ev_i.append(np.arange(gt_ns.size))
    rad_ns = []
    for ri, rd in enumerate(radars):
        ns = to_ns(rd['t'])
        rad_ns.append(ns)
        ev_t.append(ns + rng.integers(2000000, 5000000, ns.size))
        ev_k.append(np.full(ns.size, 10 + ri))
        ev_i.append(np.arange(ns.size))
    ev_t = np.concatenate(ev_t)
    ev_k = np.concatenate(ev_k)
    ev_i = np.concatenate(ev_i)
    order = np.lexsort((ev_i, ev_k, ev_t))

    dtype = np.dtype({'names': ['x', 'y', 'z', 'intensity', 'velocity'], 'formats': ['<f4'] * 5,
                      'offsets': [0, 4, 8, 16, 20], 'itemsize': 32})
    fields = [PointField('x', 0, PointField.FLOAT32, 1), PointField('y', 4, PointField.FLOAT32, 1),
              PointField('z', 8, PointField.FLOAT32, 1), PointField('intensity', 16, PointField.FLOAT32, 1),
              PointField('velocity', 20, PointField.FLOAT32, 1)]
    cov = imu['cov']
    oc = [cov['ori'][0], 0, 0, 0, cov['ori'][1], 0, 0, 0, cov['ori'][2]]
    gc = [cov['gyr'][0], 0, 0, 0, cov['gyr'][1], 0, 0, 0, cov['gyr'][2]]
    ac = [cov['acc'][0], 0, 0, 0, cov['acc'][1], 0, 0, 0, cov['acc'][2]]
    acc, gyr, qa = imu['acc'], imu['gyr'], imu['q']
    gp, gq = gt['p'], gt['q']
    seq = {}

    bag = rosbag.Bag(path_out, 'w')
    try:
        # /tf_static, latched, one message at the start
        tfm = TFMessage()
        for fr, t, R in gt['tf_static']:
            ts = TransformStamped()
            ts.header.stamp = gtime(T0_NS)
            ts.header.frame_id = 'base_link'
            ts.child_frame_id = fr
            ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = [float(x) for x in t]
            qq = mat2quat(R)
            (ts.transform.rotation.x, ts.transform.rotation.y, ts.transform.rotation.z,
             ts.transform.rotation.w) = [float(x) for x in qq]
            tfm.transforms.append(ts)
        hdr = {'topic': '/tf_static', 'type': TFMessage._type, 'md5sum': TFMessage._md5sum,
               'message_definition': TFMessage._full_text, 'callerid': '/static_tf_publisher', 'latching': '1'}
        bag.write('/tf_static', tfm, gtime(T0_NS), connection_header=hdr)
        for e in order:
            k, i, rec = int(ev_k[e]), int(ev_i[e]), gtime(ev_t[e])
            if k == 1:
                m = Imu()
                m.header.seq = i
                m.header.stamp = gtime(imu_ns[i])
                m.header.frame_id = 'imu_link'
                m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = [float(x) for x in qa[i]]
                m.orientation_covariance = oc
                m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = [float(x) for x in gyr[i]]
                m.angular_velocity_covariance = gc
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = [float(x) for x in acc[i]]
                m.linear_acceleration_covariance = ac
                bag.write('/imu/data', m, rec)
            elif k == 2:
                m = PoseStamped()
                m.header.seq = i
                m.header.stamp = gtime(gt_ns[i])
                m.header.frame_id = 'world'
                m.pose.position.x, m.pose.position.y, m.pose.position.z = [float(x) for x in gp[i]]
                m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = \
                    [float(x) for x in gq[i]]
                bag.write('/ground_truth/pose', m, rec)
            else:
                ri = k - 10
                rd = radars[ri]
                a, b = rd['starts'][i], rd['starts'][i + 1]
                pts = rd['pts']
                arr = np.zeros(b - a, dtype)
                arr['x'] = pts['q_meas'][a:b, 0]
                arr['y'] = pts['q_meas'][a:b, 1]
                arr['z'] = pts['q_meas'][a:b, 2]
                arr['intensity'] = pts['inten'][a:b]
                arr['velocity'] = pts['dop_meas'][a:b]
                m = PointCloud2()
                m.header.seq = i
                m.header.stamp = gtime(rad_ns[ri][i])
                m.header.frame_id = rd['ex']['frame']
                m.height = 1
                m.width = b - a
                m.fields = fields
                m.is_bigendian = False
                m.point_step = 32
                m.row_step = 32 * (b - a)
                m.data = arr.tobytes()
                m.is_dense = True
                bag.write('/radar_%s/points' % rd['ex']['name'], m, rec)
    finally:
        bag.close()


# ----------------------------------------------------------------------------------------
# self checks
# ----------------------------------------------------------------------------------------


def check_doppler(traj, radars):
    worst_fd, worst_formula, n = 0.0, 0.0, 0
    h = 1e-4
    for rd in radars:
        pts = rd['pts']
        m = (pts['label'] == 0) | (pts['label'] == 1)
        if not np.any(m):
            continue
        fr = pts['frame'][m]
        tt = rd['t'][fr]
        P = pts['P'][m]
        ex = rd['ex']

        def origin(t):
            st = traj.eval(t)
            return st['p'] + mv(st['R'], ex['t']), st
        op, _ = origin(tt + h)
        om, _ = origin(tt - h)
        o0, st = origin(tt)
        fd = (np.linalg.norm(P - op, axis=1) - np.linalg.norm(P - om, axis=1)) / (2 * h)
        # independent formula from the brief: v_r = R_rb (v_b + w_b x p_b_radar)
        Rrb = np.swapaxes(ex['R'], 0, 1)
        vb = mtv(st['R'], st['v'])
        vr = mv(Rrb, vb + np.cross(st['w'], ex['t']))
        pr = mv(Rrb, mtv(st['R'], P - o0))
        form = -np.sum(pr / np.linalg.norm(pr, axis=1, keepdims=True) * vr, 1)
        worst_fd = max(worst_fd, float(np.max(np.abs(fd - pts['dop_true'][m]))))
        worst_formula = max(worst_formula, float(np.max(np.abs(form - pts['dop_true'][m]))))
        n += int(m.sum())
    ok = worst_fd < 1e-6 and worst_formula < 1e-6
    print('[%s] 1. Doppler of %d static (+mirror-ghost) points: max |v_gen - d|p-o|/dt| = %.2e m/s, '
          'max |v_gen - (-(u.v_r))| = %.2e m/s (tol 1e-6)' % ('PASS' if ok else 'FAIL', n, worst_fd, worst_formula))
    return ok


def _rk4_imu(f, w, Rwi0, v0, p0, dt):
    """RK4 with step 2*dt using samples k, k+1, k+2. returns positions at even samples."""
    from numpy import array
    g = array([0.0, 0.0, -GRAV])

    def qmul(a, b):
        x1, y1, z1, w1 = a
        x2, y2, z2, w2 = b
        return array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                      w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])

    def rot(q, v):
        return quat2mat(q) @ v

    def deriv(q, v, wk, fk):
        return 0.5 * qmul(q, array([wk[0], wk[1], wk[2], 0.0])), rot(q, fk) + g

    q = mat2quat(Rwi0)
    v = v0.copy()
    p = p0.copy()
    H = 2 * dt
    out_p = [p.copy()]
    out_q = [q.copy()]
    for k in range(0, f.shape[0] - 2, 2):
        q1, a1 = deriv(q, v, w[k], f[k])
        v1 = v
        q2, a2 = deriv(q + 0.5 * H * q1, v + 0.5 * H * a1, w[k + 1], f[k + 1])
        v2 = v + 0.5 * H * a1
        q3, a3 = deriv(q + 0.5 * H * q2, v + 0.5 * H * a2, w[k + 1], f[k + 1])
        v3 = v + 0.5 * H * a2
        q4, a4 = deriv(q + H * q3, v + H * a3, w[k + 2], f[k + 2])
        v4 = v + H * a3
        p = p + H / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        v = v + H / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        q = q + H / 6 * (q1 + 2 * q2 + 2 * q3 + q4)
        q /= np.linalg.norm(q)
        out_p.append(p.copy())
        out_q.append(q.copy())
    return np.array(out_p), np.array(out_q)


def check_imu(traj, imu, dur):
    ok_all = True
    t = imu['t']
    dt = 1.0 / IMU_RATE
    st = imu['st']
    starts = [0.0, max(0.0, dur / 2 - 30.0)]
    for t_a in starts:
        k0 = int(round(t_a * IMU_RATE))
        k1 = min(k0 + int(60 * IMU_RATE), t.size - 1)
        if (k1 - k0) % 2:
            k1 -= 1
        R0 = st['R'][k0]
        Lb0 = imu['Lb'][k0]
        p0 = st['p'][k0] + R0 @ Lb0
        v0 = st['v'][k0] + R0 @ (np.cross(st['w'][k0], Lb0) + imu['dd'][k0])
        P, Q = _rk4_imu(imu['f_true'][k0:k1 + 1], imu['w_true'][k0:k1 + 1], imu['Rwi'][k0], v0, p0, dt)
        ks = np.arange(k0, k1 + 1, 2)
        p_gt = st['p'][ks] + mv(st['R'][ks], np.broadcast_to(IMU_T, (ks.size, 3)))
        err = np.linalg.norm(P - p_gt, axis=1)
        Rgt = mm(st['R'][ks], IMU_R)
        aerr = np.linalg.norm(vee_log(mm(np.swapaxes(quat2mat(Q), 1, 2), Rgt)), axis=1)
        dist = float(np.sum(np.linalg.norm(np.diff(p_gt, axis=0), axis=1)))
        ok = err.max() < 0.03
        ok_all &= ok
        print('[%s] 2. IMU dead-reckoning (noise/bias-free, incl. vibration) t=%.0f..%.0f s, %.1f m travelled: '
              'max pos err %.2e m, final %.2e m, max att err %.2e deg (tol 3 cm)'
              % ('PASS' if ok else 'FAIL', t[k0], t[k1], dist, err.max(), err[-1], aerr.max() / DEG))
    # finite-difference consistency of the kinematic quantities
    tt = np.linspace(1.0, dur - 1.0, 2000)
    h = 1e-4
    sp, sm, s0 = traj.eval(tt + h), traj.eval(tt - h), traj.eval(tt)
    v_fd = (sp['p'] - sm['p']) / (2 * h)
    a_fd = (sp['v'] - sm['v']) / (2 * h)
    w_fd = vee_log(mm(np.swapaxes(sm['R'], 1, 2), sp['R'])) / (2 * h)
    ev = np.abs(v_fd - s0['v']).max()
    ea = np.abs(a_fd - s0['a']).max()
    ew = np.abs(w_fd - s0['w']).max()
    vb = mtv(s0['R'], s0['v'])
    lat = np.abs(vb[:, 1:]).max()
    ok = ev < 1e-6 and ea < 1e-5 and ew < 1e-6 and lat < 1e-9
    ok_all &= ok
    print('[%s] 2b. kinematic consistency: |v-dp/dt| %.1e, |a-dv/dt| %.1e, |w-log(R^T dR)| %.1e, '
          'max lateral/vertical body velocity %.1e' % ('PASS' if ok else 'FAIL', ev, ea, ew, lat))
    return ok_all


def check_bag(path_out, imu, gt, radars):
    import rosbag
    ok = True
    msgs = []
    bag = rosbag.Bag(path_out)
    info = bag.get_type_and_topic_info()
    counts = {k: v.message_count for k, v in info.topics.items()}
    expected = {'/imu/data': imu['t'].size, '/ground_truth/pose': gt['t'].size, '/tf_static': 1}
    for rd in radars:
        expected['/radar_%s/points' % rd['ex']['name']] = rd['t'].size
    cnt_ok = counts == expected
    ok &= cnt_ok
    last_rec = None
    order_ok = True
    stamp_ok = True
    delay_ok = True
    last_stamp = {}
    layout_ok = True
    frame_ok = True
    npts = []
    latched = False
    dmin, dmax = 1e9, -1e9
    for c in bag._get_connections():
        if c.topic == '/tf_static':
            latched = c.header.get('latching') in ('1', b'1')
    for topic, msg, rec in bag.read_messages():
        if last_rec is not None and rec < last_rec:
            order_ok = False
        last_rec = rec
        st = msg.transforms[0].header.stamp if topic == '/tf_static' else msg.header.stamp
        if topic in last_stamp and st <= last_stamp[topic]:
            stamp_ok = False
        last_stamp[topic] = st
        if topic != '/tf_static':
            dl = (rec - st).to_sec()
            dmin, dmax = min(dmin, dl), max(dmax, dl)
            if not (0.0009 <= dl <= 0.0051):
                delay_ok = False
        if topic.startswith('/radar_'):
            lay = [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
            if lay != [('x', 0, 7, 1), ('y', 4, 7, 1), ('z', 8, 7, 1), ('intensity', 16, 7, 1), ('velocity', 20, 7, 1)] \
                    or msg.point_step != 32 or msg.is_bigendian or len(msg.data) != 32 * msg.width:
                layout_ok = False
            if msg.header.frame_id != 'radar_' + topic.split('/')[1][len('radar_'):]:
                frame_ok = False
            npts.append(msg.width)
        elif topic == '/imu/data' and msg.header.frame_id != 'imu_link':
            frame_ok = False
        elif topic == '/ground_truth/pose' and msg.header.frame_id != 'world':
            frame_ok = False
    bag.close()
    ok &= order_ok and stamp_ok and delay_ok and layout_ok and frame_ok and latched
    npts = np.array(npts)
    print('[%s] 3. bag read-back: counts %s; record-time order %s; per-topic stamps increasing %s; '
          'record delay %.1f..%.1f ms %s; PointCloud2 layout x@0 y@4 z@8 intensity@16 velocity@20 step 32 %s; '
          'frame_ids %s; /tf_static latched %s; points/frame min %d median %d max %d'
          % ('PASS' if ok else 'FAIL', 'OK' if cnt_ok else ('MISMATCH %s vs %s' % (counts, expected)),
             order_ok, stamp_ok, dmin * 1e3, dmax * 1e3, delay_ok, layout_ok, frame_ok, latched,
             npts.min(), np.median(npts), npts.max()))
    return ok


def check_consumer(path_out, stem):
    """bag-only view: GT poses + /tf_static -> expected Doppler and IMU standstill readings."""
    import rosbag
    bag = rosbag.Bag(path_out)
    tf = {}
    gt_t, gt_p, gt_q = [], [], []
    imu_t, imu_a, imu_g = [], [], []
    radar = []
    for topic, msg, rec in bag.read_messages():
        if topic == '/tf_static':
            for ts in msg.transforms:
                tr, ro = ts.transform.translation, ts.transform.rotation
                tf[ts.child_frame_id] = (np.array([tr.x, tr.y, tr.z]), quat2mat(np.array([ro.x, ro.y, ro.z, ro.w])))
        elif topic == '/ground_truth/pose':
            gt_t.append(msg.header.stamp.to_nsec())
            p, q = msg.pose.position, msg.pose.orientation
            gt_p.append([p.x, p.y, p.z])
            gt_q.append([q.x, q.y, q.z, q.w])
        elif topic == '/imu/data':
            imu_t.append(msg.header.stamp.to_nsec())
            imu_a.append([msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z])
            imu_g.append([msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z])
        elif topic.startswith('/radar_') and msg.width > 0:
            arr = np.frombuffer(msg.data, dtype=np.dtype({'names': ['x', 'y', 'z', 'v'], 'formats': ['<f4'] * 4,
                                                          'offsets': [0, 4, 8, 20], 'itemsize': 32}))
            radar.append((msg.header.stamp.to_nsec(), msg.header.frame_id, arr))
    bag.close()
    gt_t = (np.array(gt_t) - T0_NS) * 1e-9
    gt_p = np.array(gt_p)
    gR = quat2mat(np.array(gt_q))
    # GT velocity / body rate by central differences
    gv = np.gradient(gt_p, gt_t, axis=0)
    wb = np.zeros_like(gt_p)
    wb[1:-1] = vee_log(mm(np.swapaxes(gR[:-2], 1, 2), gR[2:])) / (gt_t[2:] - gt_t[:-2])[:, None]
    res, ego = [], []
    for tns, fr, arr in radar:
        t = (tns - T0_NS) * 1e-9
        k = int(np.clip(np.searchsorted(gt_t, t) - 1, 1, gt_t.size - 3))
        a = (t - gt_t[k]) / (gt_t[k + 1] - gt_t[k])
        v = (1 - a) * gv[k] + a * gv[k + 1]
        w = (1 - a) * wb[k] + a * wb[k + 1]
        R = gR[k] if a < 0.5 else gR[k + 1]
        tb, Rb = tf[fr]
        vr = Rb.T @ (R.T @ v + np.cross(w, tb))
        P = np.stack([arr['x'], arr['y'], arr['z']], 1).astype(float)
        u = P / np.linalg.norm(P, axis=1, keepdims=True)
        pred = -u @ vr
        res.append(arr['v'] - pred)
        if np.linalg.norm(vr) > 0.3 and arr.size >= 8:
            # per-frame robust LS ego-velocity (IRLS with Cauchy weights)
            y = arr['v'].astype(float)
            est = np.linalg.lstsq(-u, y, rcond=None)[0]
            for _ in range(8):
                rr = -u @ est - y
                ww = 1.0 / (1.0 + (rr / 0.1) ** 2)
                est = np.linalg.lstsq(-u * ww[:, None], y * ww, rcond=None)[0]
            ego.append(np.linalg.norm(est - vr))
    res = np.abs(np.concatenate(res))
    ego = np.array(ego)
    ok_d = np.median(res) < 0.08 and np.mean(res < 0.15) > 0.8
    print('[%s] 4a. bag-only Doppler vs GT(+tf_static) prediction: median |res| %.3f m/s, %.1f%% within 0.15 m/s; '
          'per-frame robust LS ego-velocity error median %.3f m/s (p90 %.3f, %d frames)'
          % ('PASS' if ok_d else 'FAIL', np.median(res), 100 * np.mean(res < 0.15), np.median(ego),
             np.percentile(ego, 90), ego.size))
    imu_t = (np.array(imu_t) - T0_NS) * 1e-9
    imu_a, imu_g = np.array(imu_a), np.array(imu_g)
    tr = json.load(open(stem + '.truth.json'))
    bt = np.array(tr['bias_history']['t_rel'])
    m = (imu_t > 0.5) & (imu_t < 4.5)
    R0 = gR[0] @ tf['imu_link'][1]
    f_exp = R0.T @ np.array([0.0, 0.0, GRAV])
    ba = np.array(tr['bias_history']['accel'])[(bt > 0.5) & (bt < 4.5)].mean(0)
    bg = np.array(tr['bias_history']['gyro'])[(bt > 0.5) & (bt < 4.5)].mean(0)
    ea = np.abs(imu_a[m].mean(0) - f_exp - ba).max()
    eg = np.abs(imu_g[m].mean(0) - bg).max()
    ok_i = ea < 0.01 and eg < 2e-4
    print('[%s] 4b. initial standstill: mean accel %s (expected R^T g + b_a = %s), |diff| %.4f m/s^2; '
          'mean gyro - b_g %.1e rad/s' % ('PASS' if ok_i else 'FAIL', np.round(imu_a[m].mean(0), 3),
                                         np.round(f_exp + ba, 3), ea, eg))
    return ok_d and ok_i


# ----------------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenario', choices=['loop', 'slope'], required=True)
    ap.add_argument('--seed', type=int, required=True)
    ap.add_argument('--imu', choices=['pixhawk', 'vn100'], default='pixhawk')
    ap.add_argument('--clutter-removal', choices=['on', 'off'], default='on')
    ap.add_argument('--gyro-bias-walk', type=float, default=None, metavar='RAD_S_SQRT_S',
                    help="override the profile's gyro bias random walk (rad/s/sqrt(s))")
    ap.add_argument('-o', '--output', required=True)
    ap.add_argument('--selfcheck', action='store_true', help='run self-checks after writing')
    args = ap.parse_args()
    t_start = time.time()
    out = args.output
    stem = out[:-4] if out.endswith('.bag') else out
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    ss = np.random.SeedSequence([args.seed, {'loop': 11, 'slope': 22}[args.scenario]])
    r_scn, r_tun, r_sc, r_imu, r_rad, r_bag = [np.random.default_rng(s) for s in ss.spawn(6)]

    path, prof, tcfg, persons, meta = build_scenario(args.scenario, r_scn)
    traj = Traj(path, prof)
    dur = prof.duration
    tun = Tunnel(path, tcfg, r_tun)
    sc = tun.scatterers(r_sc)
    t1 = time.time()
    imu = simulate_imu(traj, dur, args.imu, r_imu, args.gyro_bias_walk)
    t2 = time.time()
    radars = simulate_radars(traj, dur, tun, sc, persons, r_rad, args.clutter_removal == 'on')
    t3 = time.time()
    # ground truth
    tg = np.arange(int(math.floor(dur * GT_RATE + 1e-9)) + 1) / GT_RATE
    sg = traj.eval(tg)
    gq = continuous_quats(mat2quat(sg['R']))
    exs = radar_extrinsics()
    tf_static = [(e['frame'], e['t'], e['R']) for e in exs] + [('imu_link', IMU_T, IMU_R)]
    gt = dict(t=tg, p=sg['p'], q=gq, tf_static=tf_static)
    write_bag(out, imu, gt, radars, r_bag)
    t4 = time.time()
    with open(stem + '.gt.tum', 'w') as fh:
        ns = to_ns(tg)
        for k in range(tg.size):
            fh.write('%d.%09d %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n' % (
                ns[k] // 1000000000, ns[k] % 1000000000, *sg['p'][k], *gq[k]))
    # truth json
    plen3 = float(np.sum(np.linalg.norm(np.diff(sg['p'], axis=0), axis=1)))
    stand = []
    for sgm in prof.segs:
        if sgm['kind'] == 'stand':
            stand.append([sgm['ta'], sgm['tb']])
    rstats = {}
    for rd in radars:
        lab = rd['pts']['label']
        nfr = rd['t'].size
        cnts = np.diff(rd['starts'])
        mv_ = traj.eval(rd['t'])['speed'] > 0.05
        rstats[rd['ex']['frame']] = dict(
            frames=int(nfr), points=int(lab.size),
            points_per_frame_mean=float(cnts.mean()),
            points_per_frame_mean_moving=float(cnts[mv_].mean()) if mv_.any() else 0.0,
            points_per_frame_mean_standing=float(cnts[~mv_].mean()) if (~mv_).any() else 0.0,
            label_counts={LABELS[i]: int(np.sum(lab == i)) for i in range(len(LABELS))},
            phase_offset_s=rd['phase'])
    allab = np.concatenate([rd['pts']['label'] for rd in radars])
    ext = {}
    for e in exs:
        ext[e['frame']] = dict(parent='base_link', translation=e['t'].tolist(),
                               rotation_xyzw=mat2quat(e['R']).tolist(), rotation_matrix=e['R'].tolist())
    ext['imu_link'] = dict(parent='base_link', translation=IMU_T.tolist(), rotation_xyzw=mat2quat(IMU_R).tolist(),
                           rotation_matrix=IMU_R.tolist())
    truth = dict(
        generator='tools/scripts/independent_sim.py', scenario=args.scenario, seed=args.seed,
        imu_profile=args.imu, clutter_removal=args.clutter_removal, t0=T0_SEC, duration=dur,
        gravity=GRAV, world_frame='world: ENU, z up, origin at start of base_link',
        conventions=dict(
            extrinsic='pose of child frame in base_link: p_base = R * p_child + t (same as /tf_static)',
            imu='accel = R_wi^T (a - g_w) + b_a + n_a (g_w = [0,0,-9.81]); gyro = w_imu + b_g + n_g; biases in imu_link',
            radar_doppler='positive = range increasing; static point: v = -(u . v_radar)',
            base_link='x fwd, y left, z up, 0.12 m above floor; body velocity = [v,0,0] always',
            tum='t x y z qx qy qz qw (base_link in world)'),
        extrinsics=ext,
        imu=imu['info'],
        bias_history=imu['info'].pop('bias_history'),
        trajectory=dict(meta, duration=dur, path_length_3d_travelled=plen3,
                        closure_error_m=path.closure, standstills=stand,
                        max_speed=float(np.max(sg['speed'])),
                        final_position_error_to_start=float(np.linalg.norm(sg['p'][-1] - sg['p'][0])),
                        segments=[{k: (float(v) if isinstance(v, (float, int, np.floating)) else v)
                                   for k, v in s_.items()} for s_ in prof.segs]),
        tunnel=dict(width=2 * Tunnel.A, height=2 * Tunnel.B, floor_below_base_link=-Tunnel.FLOOR,
                    wall_roughness_rms=0.075, floor_roughness_rms=0.075 * 0.28,
                    boxes=len(tun.boxes), pillars=len(tun.pillars), scatterers=int(sc['s'].size),
                    endwalls=tcfg['endwalls']),
        persons=[dict(p, speed=1.2) for p in persons],
        radar=dict(rate_hz=RADAR_RATE, fov_deg=60.0, range_m=[RP['rmin'], RP['rmax']],
                   noise=dict(range_m=RP['sig_r'], azimuth_deg=RP['sig_az'] / DEG,
                              elevation_deg=RP['sig_el'] / DEG, doppler_mps=RP['sig_d']),
                   doppler_step=DOPPLER_STEP, timing_jitter_std_s=0.0015,
                   clutter_removal_rule='drop if quantised Doppler == 0 or |true Doppler| < 0.01 m/s',
                   outlier_fraction=float(np.mean(allab != 0)), stats=rstats),
        timing=dict(setup=t1 - t_start, imu=t2 - t1, radar=t3 - t2, bag=t4 - t3),
    )
    with open(stem + '.truth.json', 'w') as fh:
        json.dump(truth, fh, indent=1)
    t5 = time.time()
    print('wrote %s (%.1f s run, %.1f m, %d IMU, %d GT, %d radar frames, %d points, outliers %.1f%%) in %.1f s '
          '[setup %.1f imu %.1f radar %.1f bag %.1f]' % (
              out, dur, plen3, imu['t'].size, tg.size, sum(rd['t'].size for rd in radars), allab.size,
              100 * np.mean(allab != 0), t5 - t_start, t1 - t_start, t2 - t1, t3 - t2, t4 - t3))
    if args.selfcheck:
        r1 = check_doppler(traj, radars)
        r2 = check_imu(traj, imu, dur)
        r3 = check_bag(out, imu, gt, radars)
        r4 = check_consumer(out, stem)
        allok = r1 and r2 and r3 and r4
        print('SELFCHECK %s (%.1f s)' % ('PASS' if allok else 'FAIL', time.time() - t5))
        if not allok:
            sys.exit(1)


if __name__ == '__main__':
    main()
