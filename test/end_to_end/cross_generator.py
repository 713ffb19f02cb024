#!/usr/bin/env python3
"""MRIO's estimators on a recording from the independent simulator (tools/scripts/independent_sim.py).

Every other end-to-end test uses MRIO's own simulator, whose conventions the estimators were
developed against. This one generates the other simulator's Pixhawk tunnel loop (seed 1: 105 m,
400 Hz IMU mounted -90 deg about z, static clutter removal, ghosts and a person during the mid-run
stop) and runs mrio-ekf, mrio-window and dead-reckoning on it through the command line, zero
config, and mrio-ekf once more on its front radar alone (a config that lists only that topic; the
extrinsic still comes from the bag's /tf_static). Bounds are about twice what was measured (session
9: mrio-ekf 0.044 m 2D / 0.35 % RTE, mrio-window 0.072 m / 0.43 %, dead-reckoning 0.215 m / 1.18 %,
mrio-ekf front radar 0.144 m / 0.66 %): a frame, sign or lever-arm error costs metres here, the
stop among ghosts cost dead reckoning 3.2 m before it learnt to hold one, and the front radar's
sparse frames, taken for standstills, cost mrio-ekf 9 m before the standstill detector learnt that
a frame it cannot judge says nothing. Dead reckoning's bound stays at session 8's 0.30 m / 2.0 %, now
1.4x what it measures (its stops are held 0.35 s longer since session 9). mrio-ekf's 0.12 m is only 1.25x
what it measures since session 17: its Stage I now hands Stage II the position its heading corrections imply (mean 2D
over the simulator's five loops 0.130 -> 0.105 m), and on this seed the stop's heading correction
overshoots (-0.29 -> +0.20 deg), so the hand-over moves it the wrong way: 0.042 -> 0.096 m, RTE
0.28 -> 0.41 %.

Usage: cross_generator.py MRIO_BINARY. Exit 77 (skipped) where Debian's python3-numpy,
python3-rosbag or python3-sensor-msgs are missing.
"""
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
GENERATOR = os.path.join(HERE, '..', '..', 'tools', 'scripts', 'independent_sim.py')
PYTHON = '/usr/bin/python3'

# run name -> (estimator, config text or None, max 2D RMSE [m], max RTE [%])
RUNS = {
    'mrio-ekf': ('mrio-ekf', None, 0.12, 0.7),
    'mrio-window': ('mrio-window', None, 0.18, 0.9),
    'dead-reckoning': ('dead-reckoning', None, 0.30, 2.0),
    'mrio-ekf-front': ('mrio-ekf', 'radars:\n  - topic: /radar_front/points\n', 0.30, 1.3),
}


def main():
    if len(sys.argv) != 2:
        sys.exit('usage: cross_generator.py MRIO_BINARY')
    mrio = sys.argv[1]
    probe = subprocess.run([PYTHON, '-c', 'import numpy, rosbag, sensor_msgs.msg, tf2_msgs.msg'],
                           capture_output=True)
    if probe.returncode != 0:
        print('SKIP: %s lacks numpy / rosbag / sensor_msgs / tf2_msgs (Debian python3-* packages)' % PYTHON)
        return 77
    failures = []
    with tempfile.TemporaryDirectory(prefix='mrio_cross_') as tmp:
        bag = os.path.join(tmp, 'loop1.bag')
        subprocess.run([PYTHON, GENERATOR, '--scenario', 'loop', '--seed', '1', '-o', bag], check=True)
        results = {}
        for name, (est, config, max_2d, max_rte) in RUNS.items():
            out = os.path.join(tmp, name)
            cmd = [mrio, 'run', bag, '-e', est, '-o', out, '-q']
            if config:
                with open(os.path.join(tmp, name + '.yaml'), 'w') as f:
                    f.write(config)
                cmd += ['-c', os.path.join(tmp, name + '.yaml')]
            subprocess.run(cmd, check=True)
            ev = subprocess.run([mrio, 'eval', '--est', os.path.join(out, 'trajectory.tum'), '--gt',
                                 os.path.join(tmp, 'loop1.gt.tum'), '--json'],
                                check=True, capture_output=True, text=True)
            r = json.loads(ev.stdout)
            results[name] = r
            print('%-15s 2D %.3f m  3D %.3f m  RTE %.2f %%' % (name, r['rmse_2d_m'], r['ate_3d_m'], r['rte_pct']))
            if not r['rmse_2d_m'] < max_2d:
                failures.append('%s: 2D RMSE %.3f m, bound %.2f m' % (name, r['rmse_2d_m'], max_2d))
            if not r['rte_pct'] < max_rte:
                failures.append('%s: RTE %.2f %%, bound %.1f %%' % (name, r['rte_pct'], max_rte))
        # An EKF that loses to dead reckoning has a bug.
        if not results['mrio-ekf']['rmse_2d_m'] < results['dead-reckoning']['rmse_2d_m']:
            failures.append('mrio-ekf (%.3f m) does not beat dead reckoning (%.3f m)' %
                            (results['mrio-ekf']['rmse_2d_m'], results['dead-reckoning']['rmse_2d_m']))
    for f in failures:
        print('FAIL: ' + f)
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
