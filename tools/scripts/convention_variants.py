#!/usr/bin/python3
"""Rewrite a simulated bag into variants, each differing from it in ONE recording convention
(topic and frame names, tf layout, IMU frame and orientation, PointCloud2 layout, empty clouds,
ground-truth form, record times, duplicates, IMU rate and gaps, standstill length, radar subsets),
then optionally run `mrio compare` on each: a robustness audit for recordings from other tools.

Usage (Debian's /usr/bin/python3 with python3-rosbag, python3-numpy, python3-scipy, python3-nav-msgs):
  convention_variants.py SIM.bag OUTDIR [NAME_SUBSTRING ...] [--force] [--run path/to/mrio]
SIM.bag must come from `mrio sim` (topics /imu, /radar_*/points, /tf_static with imu_link).
Writes OUTDIR/<variant>.bag (+ <variant>.yaml when the variant needs a config); with --run, one
line per variant with each estimator's 2D RMSE, and any error.
"""
import copy
import math
import os
import random
import sys

try:
    import numpy as np
    import rosbag
    import rospy
    from geometry_msgs.msg import PoseStamped, TransformStamped
    from nav_msgs.msg import Odometry
    from scipy.spatial.transform import Rotation as R
    from sensor_msgs.msg import PointField
    from tf2_msgs.msg import TFMessage
except ImportError as e:
    sys.exit("convention_variants: %s; it needs Debian's /usr/bin/python3 with python3-rosbag, python3-numpy, "
             "python3-scipy, python3-geometry-msgs, python3-nav-msgs, python3-sensor-msgs and python3-tf2-msgs"
             % e)

ARGS = [a for a in sys.argv[1:]]
RUN = None
if "--run" in ARGS:
    RUN = ARGS[ARGS.index("--run") + 1]
    del ARGS[ARGS.index("--run"):ARGS.index("--run") + 2]
FORCE = "--force" in ARGS
ARGS = [a for a in ARGS if a != "--force"]
if len(ARGS) < 2:
    sys.exit(__doc__)
SRC, OUT, WANT = ARGS[0], ARGS[1], ARGS[2:]
os.makedirs(OUT, exist_ok=True)

F32, F64, U16, U8 = PointField.FLOAT32, PointField.FLOAT64, PointField.UINT16, PointField.UINT8
NP = {PointField.INT8: "i1", PointField.UINT8: "u1", PointField.INT16: "i2", PointField.UINT16: "u2",
      PointField.INT32: "i4", PointField.UINT32: "u4", F32: "f4", F64: "f8"}

print("loading", SRC, flush=True)
with rosbag.Bag(SRC) as b:
    M = [(topic, msg, t) for topic, msg, t in b.read_messages()]
T0 = min(m.header.stamp.to_sec() for tp, m, t in M if tp == "/imu")
RADARS = sorted({tp for tp, m, t in M if tp.startswith("/radar")})
TF = [m for tp, m, t in M if tp == "/tf_static"][0]
print(len(M), "messages; radars", RADARS, flush=True)

_cache = {}


def cols(msg):
    """x, y, z, intensity, velocity arrays of a simulator cloud."""
    k = id(msg)
    if k not in _cache:
        n = msg.width * msg.height
        if n == 0:
            _cache[k] = {f: np.zeros(0) for f in ("x", "y", "z", "intensity", "velocity")}
        else:
            dt = np.dtype({"names": [f.name for f in msg.fields], "formats": [NP[f.datatype] for f in msg.fields],
                           "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
            a = np.frombuffer(msg.data, dtype=dt, count=n)
            _cache[k] = {f.name: a[f.name].astype(np.float64) for f in msg.fields}
    return _cache[k]


def build(msg, spec, point_step=None, organized=False, bigendian=False, nofields_if_empty=False,
          is_dense=True):
    """New cloud from `msg`; spec = [(name, datatype, array)]."""
    out = copy.copy(msg)
    out.header = copy.copy(msg.header)
    n = len(spec[0][2]) if spec else 0
    if n == 0 and nofields_if_empty:
        out.fields, out.point_step, out.row_step, out.width, out.height, out.data = [], 0, 0, 0, 1, b""
        return out
    fields, off = [], 0
    names, formats, offsets = [], [], []
    for name, dtp, _ in spec:
        fields.append(PointField(name=name, offset=off, datatype=dtp, count=1))
        names.append(name)
        formats.append((">" if bigendian else "<") + NP[dtp])
        offsets.append(off)
        off += np.dtype(NP[dtp]).itemsize
    step = max(off, point_step or 0)
    dt = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    a = np.zeros(n, dtype=dt)
    for name, _, arr in spec:
        a[name] = arr
    out.fields = fields
    out.point_step = step
    out.is_bigendian = bigendian
    out.is_dense = is_dense
    if organized:
        out.height, out.width = n, 1
    else:
        out.height, out.width = 1, n
    out.row_step = step * out.width
    out.data = a.tobytes()
    return out


def std_spec(c, vel_name="velocity", dtype=F32, intensity=True):
    s = [("x", dtype, c["x"]), ("y", dtype, c["y"]), ("z", dtype, c["z"])]
    if intensity:
        s.append(("intensity", dtype, c["intensity"]))
    s.append((vel_name, dtype, c["velocity"]))
    return s


def map_clouds(fn):
    def v(msgs):
        return [(tp, fn(m) if tp in RADARS else m, t) for tp, m, t in msgs]
    return v


def rtime(sec):
    return rospy.Time.from_sec(max(sec, 1e-9))


def shift_header(m, dt):
    m2 = copy.copy(m)
    m2.header = copy.copy(m.header)
    m2.header.stamp = rtime(m.header.stamp.to_sec() + dt)
    return m2


def pose_of(tr):
    q = tr.transform.rotation
    p = tr.transform.translation
    return R.from_quat([q.x, q.y, q.z, q.w]), np.array([p.x, p.y, p.z])


def make_tr(parent, child, rot, p, stamp):
    tr = TransformStamped()
    tr.header.frame_id = parent
    tr.header.stamp = stamp
    tr.child_frame_id = child
    q = rot.as_quat()
    tr.transform.rotation.x, tr.transform.rotation.y, tr.transform.rotation.z, tr.transform.rotation.w = q
    tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z = p
    return tr


def tf_msg(trs):
    m = TFMessage()
    m.transforms = trs
    return m


def replace_tf(msgs, new_list):
    """Drop /tf_static, add [(topic, msg, t)]."""
    out = [x for x in msgs if x[0] != "/tf_static"]
    return new_list + out


def rename(msgs, topics=None, frames=None):
    topics = topics or {}
    frames = frames or {}
    out = []
    for tp, m, t in msgs:
        if tp == "/tf_static":
            m2 = copy.deepcopy(m)
            for tr in m2.transforms:
                tr.header.frame_id = frames.get(tr.header.frame_id, tr.header.frame_id)
                tr.child_frame_id = frames.get(tr.child_frame_id, tr.child_frame_id)
            m = m2
        elif hasattr(m, "header") and m.header.frame_id in frames:
            m = copy.copy(m)
            m.header = copy.copy(m.header)
            m.header.frame_id = frames[m.header.frame_id]
        out.append((topics.get(tp, tp), m, t))
    return out


# --- IMU rotation helpers ----------------------------------------------------------------
R_BI = pose_of([tr for tr in TF.transforms if tr.child_frame_id == "imu_link"][0])[0]
P_BI = pose_of([tr for tr in TF.transforms if tr.child_frame_id == "imu_link"][0])[1]


def imu_to_frame(m, R_bnew, frame):
    """Re-express an IMU message given in imu_link into a frame with rotation R_bnew w.r.t. base_link."""
    m2 = copy.copy(m)
    m2.header = copy.copy(m.header)
    m2.header.frame_id = frame
    Rn = R_bnew.inv() * R_BI  # imu_link -> new frame
    a = Rn.apply([m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z])
    w = Rn.apply([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z])
    m2.linear_acceleration = copy.copy(m.linear_acceleration)
    m2.angular_velocity = copy.copy(m.angular_velocity)
    m2.linear_acceleration.x, m2.linear_acceleration.y, m2.linear_acceleration.z = a
    m2.angular_velocity.x, m2.angular_velocity.y, m2.angular_velocity.z = w
    q = m.orientation
    q_wi = R.from_quat([q.x, q.y, q.z, q.w])
    q_wn = q_wi * R_BI.inv() * R_bnew  # q_wb * q_bn
    m2.orientation = copy.copy(m.orientation)
    m2.orientation.x, m2.orientation.y, m2.orientation.z, m2.orientation.w = q_wn.as_quat()
    return m2


def imu_rotated_variant(R_bnew, frame, p=None):
    def v(msgs):
        out = []
        for tp, m, t in msgs:
            if tp == "/imu":
                m = imu_to_frame(m, R_bnew, frame)
            elif tp == "/tf_static":
                m = copy.deepcopy(m)
                m.transforms = [tr for tr in m.transforms if tr.child_frame_id != "imu_link"]
                if frame != "base_link":
                    m.transforms.append(make_tr("base_link", frame, R_bnew, P_BI if p is None else p,
                                                TF.transforms[0].header.stamp))
            out.append((tp, m, t))
        return out
    return v


def map_imu(fn):
    def v(msgs):
        return [(tp, fn(copy.copy(m)) if tp == "/imu" else m, t) for tp, m, t in msgs]
    return v


def imu_no_orientation(m):
    m.orientation = copy.copy(m.orientation)
    m.orientation.x = m.orientation.y = m.orientation.z = m.orientation.w = 0.0
    m.orientation_covariance = [-1.0] + [0.0] * 8
    return m


def imu_zero_cov(m):
    m.orientation_covariance = [0.0] * 9
    m.angular_velocity_covariance = [0.0] * 9
    m.linear_acceleration_covariance = [0.0] * 9
    return m


def imu_identity_orientation(m):
    m.orientation = copy.copy(m.orientation)
    m.orientation.x = m.orientation.y = m.orientation.z = 0.0
    m.orientation.w = 1.0
    m.orientation_covariance = [0.0] * 9
    return m


def imu_yaw_offset(m):
    q = m.orientation
    qn = R.from_euler("z", 37, degrees=True) * R.from_quat([q.x, q.y, q.z, q.w])
    m.orientation = copy.copy(q)
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = qn.as_quat()
    return m


def imu_frame(frame):
    def f(m):
        m.header = copy.copy(m.header)
        m.header.frame_id = frame
        return m
    return f


# --- variants ------------------------------------------------------------------------------
V = {}


def variant(name, cfg=None):
    def deco(fn):
        V[name] = (fn, cfg)
        return fn
    return deco


V["v00_identity"] = (lambda msgs: msgs, None)

ORDER = ["/radar_front/points", "/radar_left/points", "/radar_rear/points", "/radar_right/points",
         "/radar_front_up/points", "/radar_rear_up/points"]


@variant("v01a_topics_frames")
def _(msgs):
    topics = {tp: "/radar_%d/points" % k for k, tp in enumerate(ORDER)}
    topics["/imu"] = "/imu/data"
    topics["/ground_truth/pose"] = "/vicon/base_link/pose"
    frames = {tp.split("/")[1]: "radar_%d_link" % k for k, tp in enumerate(ORDER)}
    frames["imu_link"] = "imu_sensor_link"
    frames["odom"] = "world"
    return rename(msgs, topics, frames)


@variant("v01b_body_base_footprint")
def _(msgs):
    return rename(msgs, frames={"base_link": "base_footprint"})


V["v01c_body_base_footprint_cfg"] = (V["v01b_body_base_footprint"][0], "body_frame: base_footprint\n")


@variant("v01d_leading_slash_frames")
def _(msgs):
    frames = {tp.split("/")[1]: "/" + tp.split("/")[1] for tp in RADARS}
    frames.update({"imu_link": "/imu_link", "base_link": "/base_link", "odom": "/odom"})
    return rename(msgs, frames=frames)


@variant("v02a_tf_chain")
def _(msgs):
    st = TF.transforms[0].header.stamp
    R_m, p_m = R.from_euler("z", 10, degrees=True), np.array([0.05, 0.0, 0.2])
    R_im, p_im = R.from_euler("x", 90, degrees=True), np.array([-0.06, 0.0, 0.1])
    trs = [make_tr("base_link", "radar_mount", R_m, p_m, st), make_tr("base_link", "imu_mount", R_im, p_im, st)]
    for tr in TF.transforms:
        Rb, pb = pose_of(tr)
        if tr.child_frame_id == "imu_link":
            Rp, pp = R_im, p_im
            parent = "imu_mount"
        else:
            Rp, pp = R_m, p_m
            parent = "radar_mount"
        trs.append(make_tr(parent, tr.child_frame_id, Rp.inv() * Rb, Rp.inv().apply(pb - pp), st))
    return replace_tf(msgs, [("/tf_static", tf_msg(trs), rtime(T0))])


@variant("v02b_tf_split")
def _(msgs):
    return replace_tf(msgs, [("/tf_static", tf_msg([tr]), rtime(T0)) for tr in TF.transforms])


@variant("v02c_tf_late_5s")
def _(msgs):
    return replace_tf(msgs, [("/tf_static", TF, rtime(T0 + 5.0))])


@variant("v02d_tf_split_spread_late")
def _(msgs):
    return replace_tf(msgs, [("/tf_static", tf_msg([tr]), rtime(T0 + 1.0 + 2.0 * k))
                             for k, tr in enumerate(TF.transforms)])


@variant("v02e_tf_on_dynamic_tf")
def _(msgs):
    out = [x for x in msgs if x[0] != "/tf_static"]
    for k in range(int(219 * 10)):
        t = T0 + 0.1 * k
        trs = copy.deepcopy(TF.transforms)
        for tr in trs:
            tr.header.stamp = rtime(t)
        out.append(("/tf", tf_msg(trs), rtime(t)))
    return out


@variant("v02f_tf_reversed_edges")
def _(msgs):
    st = TF.transforms[0].header.stamp
    trs = []
    for tr in TF.transforms:
        Rb, pb = pose_of(tr)
        trs.append(make_tr(tr.child_frame_id, "base_link", Rb.inv(), -(Rb.inv().apply(pb)), st))
    return replace_tf(msgs, [("/tf_static", tf_msg(trs), rtime(T0))])


V["v03a_imu_rot_z90"] = (imu_rotated_variant(R.from_euler("z", 90, degrees=True), "imu_link"), None)
V["v03b_imu_rot_y180_z90"] = (imu_rotated_variant(R.from_euler("zy", [90, 180], degrees=True), "imu_link"), None)
V["v03c_imu_in_base_link"] = (imu_rotated_variant(R.identity(), "base_link"), None)
V["v03d_imu_frame_empty"] = (map_imu(imu_frame("")), None)
V["v03e_imu_frame_no_tf"] = (map_imu(imu_frame("imu_other")), None)
V["v04a_imu_no_orientation"] = (map_imu(imu_no_orientation), None)
V["v04b_imu_zero_covariances"] = (map_imu(imu_zero_cov), None)
V["v04c_imu_identity_orientation_cov0"] = (map_imu(imu_identity_orientation), None)
V["v04d_imu_orientation_yaw37"] = (map_imu(imu_yaw_offset), None)

V["v05a_field_order"] = (map_clouds(lambda m: build(m, list(reversed(std_spec(cols(m)))))), None)


def _extra(m):
    c = cols(m)
    rng = np.sqrt(c["x"] ** 2 + c["y"] ** 2 + c["z"] ** 2)
    return build(m, [("x", F32, c["x"]), ("y", F32, c["y"]), ("z", F32, c["z"]), ("range", F32, rng),
                     ("intensity", F32, c["intensity"]), ("noise", F32, np.full(len(rng), 3.0)),
                     ("velocity", F32, c["velocity"]), ("ring", U8, np.zeros(len(rng)))], point_step=48)


V["v05b_extra_fields_padding48"] = (map_clouds(_extra), None)
V["v05c_no_intensity"] = (map_clouds(lambda m: build(m, std_spec(cols(m), intensity=False))), None)
V["v05d_velocity_named_doppler"] = (map_clouds(lambda m: build(m, std_spec(cols(m), "doppler"))), None)
V["v05e_velocity_named_radial_velocity"] = (map_clouds(lambda m: build(m, std_spec(cols(m), "radial_velocity"))), None)
V["v05e2_radial_velocity_cfg"] = (V["v05e_velocity_named_radial_velocity"][0], "RADIAL")
V["v05f_float64"] = (map_clouds(lambda m: build(m, std_spec(cols(m), dtype=F64))), None)
V["v05g_intensity_uint16"] = (map_clouds(lambda m: build(
    m, [("x", F32, cols(m)["x"]), ("y", F32, cols(m)["y"]), ("z", F32, cols(m)["z"]),
        ("intensity", U16, np.round(cols(m)["intensity"])), ("velocity", F32, cols(m)["velocity"])])), None)
V["v05h_organized_height_n"] = (map_clouds(lambda m: build(m, std_spec(cols(m)), organized=True)), None)


def _nan(m):
    c = dict(cols(m))
    k = 3
    c = {f: np.concatenate([a, np.full(k, np.nan)]) for f, a in c.items()}
    return build(m, std_spec(c), is_dense=False)


V["v05i_nan_points_not_dense"] = (map_clouds(_nan), None)
V["v05j_empty_clouds_no_fields"] = (map_clouds(lambda m: build(m, std_spec(cols(m)), nofields_if_empty=True)), None)


@variant("v05k_empty_clouds_not_published")
def _(msgs):
    return [x for x in msgs if not (x[0] in RADARS and x[1].width * x[1].height == 0)]


V["v05l_bigendian"] = (map_clouds(lambda m: build(m, std_spec(cols(m)), bigendian=True)), None)


# --- ground truth -----------------------------------------------------------------------------
def map_gt(fn):
    def v(msgs):
        out = []
        for tp, m, t in msgs:
            if tp == "/ground_truth/pose":
                r = fn(m, t)
                if r is None:
                    continue
                out.append(r)
            else:
                out.append((tp, m, t))
        return out
    return v


def _gt_other(m, t):
    m2 = copy.deepcopy(m)
    Rw = R.from_euler("z", 30, degrees=True)
    pw = np.array([10.0, -5.0, 1.0])
    p = m.pose.position
    q = m.pose.orientation
    pn = Rw.apply([p.x, p.y, p.z]) + pw
    qn = (Rw * R.from_quat([q.x, q.y, q.z, q.w])).as_quat()
    m2.pose.position.x, m2.pose.position.y, m2.pose.position.z = pn
    m2.pose.orientation.x, m2.pose.orientation.y, m2.pose.orientation.z, m2.pose.orientation.w = qn
    m2.header.frame_id = "map"
    return ("/ground_truth/pose", m2, t)


V["v06a_gt_other_frame"] = (map_gt(_gt_other), None)
V["v06b_gt_10hz"] = (map_gt(lambda m, t: ("/ground_truth/pose", m, t)
                            if round((m.header.stamp.to_sec() - T0) * 100) % 10 == 0 else None), None)
V["v06b2_gt_2hz"] = (map_gt(lambda m, t: ("/ground_truth/pose", m, t)
                            if round((m.header.stamp.to_sec() - T0) * 100) % 50 == 0 else None), None)
V["v06c_gt_starts_20s_late"] = (map_gt(lambda m, t: ("/ground_truth/pose", m, t)
                                       if m.header.stamp.to_sec() >= T0 + 20 else None), None)


def _odom(m, t):
    o = Odometry()
    o.header = m.header
    o.child_frame_id = "base_link"
    o.pose.pose = m.pose
    return ("/ground_truth/odom", o, t)


V["v06d_gt_odometry"] = (map_gt(_odom), None)


@variant("v06e_second_pose_topic")
def _(msgs):
    extra = [("/mavros/local_position/pose", m, t) for tp, m, t in msgs if tp == "/ground_truth/pose"][::10]
    return msgs + extra


# --- timing -----------------------------------------------------------------------------------
@variant("v07a_radar_stamp_plus50ms")
def _(msgs):
    return [(tp, shift_header(m, 0.05) if tp in RADARS else m, t) for tp, m, t in msgs]


@variant("v07b_record_jitter_0_300ms")
def _(msgs):
    rnd = random.Random(1)
    return [(tp, m, t if tp == "/tf_static" else rtime(t.to_sec() + rnd.uniform(0, 0.3))) for tp, m, t in msgs]


@variant("v07c_radar_record_latency_700ms")
def _(msgs):
    return [(tp, m, rtime(t.to_sec() + 0.7) if tp in RADARS else t) for tp, m, t in msgs]


@variant("v07d_written_shuffled")
def _(msgs):
    l = list(msgs)
    random.Random(2).shuffle(l)
    return l


@variant("v07e_duplicated_msgs")
def _(msgs):
    out = []
    for x in msgs:
        out.append(x)
        if x[0] in RADARS or x[0] == "/imu":
            out.append(x)
    return out


@variant("v07f_imu_100hz")
def _(msgs):
    out, k = [], 0
    for x in msgs:
        if x[0] == "/imu":
            k += 1
            if k % 2 == 0:
                continue
        out.append(x)
    return out


@variant("v07g_imu_400hz")
def _(msgs):
    out, prev = [], None
    for tp, m, t in msgs:
        if tp == "/imu":
            if prev is not None:
                mid = copy.deepcopy(m)
                ts = 0.5 * (prev.header.stamp.to_sec() + m.header.stamp.to_sec())
                mid.header.stamp = rtime(ts)
                for a in ("linear_acceleration", "angular_velocity"):
                    va, vb = getattr(prev, a), getattr(m, a)
                    for ax in "xyz":
                        setattr(getattr(mid, a), ax, 0.5 * (getattr(va, ax) + getattr(vb, ax)))
                out.append((tp, mid, rtime(ts)))
            prev = m
        out.append((tp, m, t))
    return out


@variant("v07h_imu_gap_2s_at_100s")
def _(msgs):
    return [x for x in msgs if not (x[0] == "/imu" and T0 + 100 <= x[1].header.stamp.to_sec() < T0 + 102)]


@variant("v07i_imu_stamp_jitter_1ms")
def _(msgs):
    rnd = np.random.default_rng(3)
    return [(tp, shift_header(m, rnd.normal(0, 0.001)) if tp == "/imu" else m, t) for tp, m, t in msgs]


@variant("v07j_sim_time_from_zero")
def _(msgs):
    out = []
    for tp, m, t in msgs:
        if tp == "/tf_static":
            m = copy.deepcopy(m)
            for tr in m.transforms:
                tr.header.stamp = rospy.Time(0)
            out.append((tp, m, rtime(t.to_sec() - T0)))
        else:
            out.append((tp, shift_header(m, -T0), rtime(t.to_sec() - T0)))
    return out


@variant("v07k_sim_time_from_1s")
def _(msgs):
    out = []
    for tp, m, t in msgs:
        if tp == "/tf_static":
            out.append((tp, m, rtime(t.to_sec() - T0 + 1)))
        else:
            out.append((tp, shift_header(m, -T0 + 1), rtime(t.to_sec() - T0 + 1)))
    return out


def cut(start):
    def v(msgs):
        tf = [(tp, m, rtime(T0 + start)) for tp, m, t in msgs if tp == "/tf_static"]
        return tf + [x for x in msgs if x[0] != "/tf_static" and x[1].header.stamp.to_sec() >= T0 + start]
    return v


V["v08a_standstill_3s"] = (cut(4.16), None)
V["v08b_standstill_1s"] = (cut(6.16), None)
V["v08c_start_while_accelerating"] = (cut(7.3), None)
V["v08d_no_standstill_moving"] = (cut(9.0), None)


@variant("v09a_radar_order_reversed_names")
def _(msgs):
    topics = {tp: "/radar_%s/points" % chr(ord("a") + k) for k, tp in enumerate(reversed(ORDER))}
    out = rename(msgs, topics)
    out2 = []
    for tp, m, t in out:
        if tp == "/tf_static":
            m = tf_msg(list(reversed(m.transforms)))
        out2.append((tp, m, t))
    return out2


def subset(keep):
    def v(msgs):
        return [x for x in msgs if not (x[0] in RADARS and x[0] not in keep)]
    return v


V["v09b_subset3_front_left_rear"] = (subset({"/radar_front/points", "/radar_left/points", "/radar_rear/points"}), None)
V["v09c_subset2_front_rear"] = (subset({"/radar_front/points", "/radar_rear/points"}), None)
V["v09d_single_front"] = (subset({"/radar_front/points"}), None)


def write(name, msgs):
    path = os.path.join(OUT, name + ".bag")
    with rosbag.Bag(path + ".tmp", "w") as b:
        for tp, m, t in msgs:
            b.write(tp, m, t)
    os.replace(path + ".tmp", path)
    return path


def run_compare(mrio, bag):
    """2D RMSE per estimator (or 'failed: ...') from `mrio compare`'s table."""
    import re
    import subprocess
    out = os.path.join(OUT, "runs", os.path.basename(bag)[:-4])
    cmd = [mrio, "compare", bag, "-e", "mrio-ekf,mrio-window,ekf-rio,dead-reckoning", "--no-plots", "-o", out]
    cfg = bag[:-4] + ".yaml"
    if os.path.exists(cfg):
        cmd[3:3] = ["-c", cfg]
    p = subprocess.run(cmd, capture_output=True, text=True)
    rows = {}
    for line in p.stdout.splitlines():
        m = re.match(r"\| (dead-reckoning|ekf-rio|mrio-ekf|mrio-window) \| ([^|]+) \|", line)
        if m and m.group(1) not in rows:
            rows[m.group(1)] = m.group(2).strip()
    err = p.stderr.strip().splitlines()
    return p.returncode, rows, err[-1] if err else ""


if __name__ == "__main__":
    for name, (fn, cfg) in V.items():
        if WANT and not any(w in name for w in WANT):
            continue
        path = os.path.join(OUT, name + ".bag")
        if os.path.exists(path) and not FORCE:
            print("exists", path, flush=True)
        else:
            msgs = fn(M)
            write(name, msgs)
            if cfg:
                with open(os.path.join(OUT, name + ".yaml"), "w") as f:
                    if cfg == "RADIAL":
                        f.write("radars:\n" + "".join("  - {topic: %s, doppler_field: radial_velocity}\n" % tp
                                                      for tp in RADARS))
                    else:
                        f.write(cfg)
            print("wrote", path, len(msgs), flush=True)
        if RUN:
            rc, rows, err = run_compare(RUN, path)
            cells = " ".join("%s=%s" % (k, rows.get(k, "-")) for k in
                             ("mrio-ekf", "mrio-window", "ekf-rio", "dead-reckoning"))
            print("  %-40s rc=%d %s%s" % (name, rc, cells, ("  | " + err[:300]) if rc else ""), flush=True)
