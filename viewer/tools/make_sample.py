#!/usr/bin/env python3
"""Makes a synthetic "rat-replay/1" recording and the replay page that plays it.

A kinematic rat (40 bodies like the faithful twin: trunk, head, two spine segments and a pelvis,
four legs of servo + thigh + shank + foot, a 19-segment tail dragged along the ground) trots at a
different speed on each of three pretend engines, so their trunks visibly diverge; the slowest one
rolls over and falls near the end (unless --no-fall). Feet stay put on the ground in stance, the
tail is a follow-the-leader chain that sags onto the ground, contacts are the stance feet and the
tail segments on the ground. Plain Python 3 (3.11+ for reading terrain TOML), no numpy.

    python3 viewer/tools/make_sample.py --out /tmp/sample.html [--json /tmp/sample.json]
    python3 viewer/tools/make_sample.py --out big.html --no-fall       # 3 x 565 frames x 40 bodies

The page is the template (viewer/replay.html) with the recording substituted exactly as the Rust
side does it (see viewer/README.md): page = template.replace(MARKER, json.replace("<", "\\u003c")).
"""

import argparse
import base64
import json
import math
import pathlib
import random
import struct
import sys

VIEWER = pathlib.Path(__file__).resolve().parent.parent
REPO = VIEWER.parent
TEMPLATE = VIEWER / "replay.html"
MARKER = "/*RAT_REPLAY_DATA*/"
FORMAT = "rat-replay/1"

GAIT_PERIOD_S = 0.752  # 8 RL steps of 0.094 s, the trot's period
RL_STEP_S = 0.094
DUTY = 0.6
STAND_HEIGHT_M = 0.064  # IMU height standing
FOOT_R = 0.004
LIFT_M = 0.012
THIGH_M, SHANK_M = 0.032, 0.034
TAIL_SEGMENTS, TAIL_LENGTH_M = 19, 0.15
FEET = ["LF", "RF", "LH", "RH"]

ENGINES = {
    # speed m/s, yaw drift rad/s, gait phase offset, label
    "mujoco": (0.150, 0.000, 0.00, "MuJoCo 3.17"),
    "rapier": (0.120, 0.006, 0.13, "Rapier"),
    "pybullet": (0.090, -0.008, 0.27, "PyBullet 3.2.7"),
}


# -- quaternions (w, x, y, z) ---------------------------------------------------------------------
def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def qrot(q, v):
    w, x, y, z = q
    vx, vy, vz = v
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


def rpy(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), as a quaternion."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def qfrom_axes(xb, yb, zb):
    """Quaternion of the rotation whose matrix has columns xb, yb, zb."""
    m00, m10, m20 = xb
    m01, m11, m21 = yb
    m02, m12, m22 = zb
    tr = m00 + m11 + m22
    if tr > 0:
        s = math.sqrt(tr + 1) * 2
        q = (s / 4, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1 + m00 - m11 - m22) * 2
        q = ((m21 - m12) / s, s / 4, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = math.sqrt(1 + m11 - m00 - m22) * 2
        q = ((m02 - m20) / s, (m01 + m10) / s, s / 4, (m12 + m21) / s)
    else:
        s = math.sqrt(1 + m22 - m00 - m11) * 2
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4)
    n = math.sqrt(sum(c * c for c in q))
    q = tuple(c / n for c in q)
    return q if q[0] >= 0 else tuple(-c for c in q)


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    n = math.sqrt(dot(a, a)) or 1.0
    return (a[0] / n, a[1] / n, a[2] / n)


def axis_quat(z_axis, forward):
    """A frame whose +z is z_axis and whose +x is as close to forward as possible."""
    zb = norm(z_axis)
    xb = sub(forward, scale(zb, dot(forward, zb)))
    if dot(xb, xb) < 1e-12:
        xb = sub((0.0, 0.0, 1.0), scale(zb, zb[2]))
    xb = norm(xb)
    return qfrom_axes(xb, cross(zb, xb), zb)


def smoothstep(u):
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)


# -- terrain --------------------------------------------------------------------------------------
def load_terrain(name):
    path = REPO / "models" / "terrains" / f"{name}.toml"
    if not path.exists():
        sys.exit(f"make_sample: no terrain {path}")
    try:
        import tomllib
    except ImportError:  # Python < 3.11: only the flat ground
        if name != "flat":
            sys.exit("make_sample: reading terrain TOML needs Python 3.11 (tomllib)")
        spec = {"name": "flat", "description": "Flat ground", "finish_line_x_m": 1.0}
    else:
        spec = tomllib.loads(path.read_text())
    prims = [{"name": "ground", "type": "plane", "pos": [0.0, 0.0, 0.0], "quat": [1.0, 0.0, 0.0, 0.0]}]
    for ob in spec.get("obstacles", []):
        shape = ob["shape"]
        r, p, y = (math.radians(a) for a in ob.get("rpy_deg", [0.0, 0.0, 0.0]))
        prim = {"name": ob["name"], "type": shape["type"], "pos": list(ob["position_m"]), "quat": list(rpy(r, p, y))}
        if shape["type"] == "box":
            prim["half_extents"] = list(shape["half_extents_m"])
        elif shape["type"] in ("cylinder", "capsule"):
            prim["radius"], prim["half_length"] = shape["radius_m"], shape["half_length_m"]
        elif shape["type"] == "sphere":
            prim["radius"] = shape["radius_m"]
        prims.append(prim)
    return {
        "name": spec["name"],
        "description": spec.get("description", ""),
        "finish_line_x_m": spec.get("finish_line_x_m"),
        "primitives": prims,
    }


def ground_height(terrain, x):
    """Height of the terrain's top surface at (x, 0): boxes pitched about y, cylinders along y."""
    h = 0.0
    for p in terrain["primitives"]:
        cx, _, cz = p["pos"]
        w, qx, qy, qz = p["quat"]
        if p["type"] == "box":
            hx, _, hz = p["half_extents"]
            th = 2 * math.atan2(qy, w)  # pitch about y (the terrains only pitch boxes)
            if abs(x - cx) <= hx * math.cos(th):
                h = max(h, cz + (hz - math.sin(th) * (x - cx)) / math.cos(th))
        elif p["type"] == "cylinder":
            r = p["radius"]
            if abs(x - cx) < r:
                h = max(h, cz + math.sqrt(r * r - (x - cx) ** 2))
    return h


# -- the robot model --------------------------------------------------------------------------------
def capsule_z(radius, half_length, pos, cls):
    return {"type": "capsule", "radius": radius, "half_length": half_length, "pos": list(pos), "quat": [1, 0, 0, 0], "class": cls}


def build_model():
    bodies = [
        {"name": "trunk", "class": "trunk", "geoms": [{"type": "box", "half_extents": [0.048, 0.0115, 0.025], "pos": [0, 0, 0], "quat": [1, 0, 0, 0], "class": "trunk"}]},
        {"name": "head", "class": "head", "geoms": [
            {"type": "sphere", "radius": 0.012, "pos": [0, 0, 0]},
            {"type": "sphere", "radius": 0.005, "pos": [0.013, 0, -0.003]},
            {"type": "sphere", "radius": 0.004, "pos": [-0.003, 0.008, 0.009]},
            {"type": "sphere", "radius": 0.004, "pos": [-0.003, -0.008, 0.009]},
        ]},
        {"name": "spine_1", "class": "spine", "geoms": [{"type": "box", "half_extents": [0.006, 0.0105, 0.012]}]},
        {"name": "spine_2", "class": "spine", "geoms": [{"type": "box", "half_extents": [0.006, 0.0105, 0.012]}]},
        {"name": "pelvis", "class": "spine", "geoms": [{"type": "box", "half_extents": [0.015, 0.030, 0.012]}]},
    ]
    for leg in FEET:
        bodies.append({"name": f"{leg}_servo", "class": "servo", "geoms": [{"type": "box", "half_extents": [0.007, 0.005, 0.009]}]})
        bodies.append({"name": f"{leg}_thigh", "class": "leg", "geoms": [capsule_z(0.0025, THIGH_M / 2, (0, 0, -THIGH_M / 2), "leg")]})
        bodies.append({"name": f"{leg}_shank", "class": "leg", "geoms": [capsule_z(0.002, SHANK_M / 2, (0, 0, -SHANK_M / 2), "leg")]})
        bodies.append({"name": f"{leg}_foot", "class": "foot", "geoms": [{"type": "sphere", "radius": FOOT_R}]})
    seg = TAIL_LENGTH_M / TAIL_SEGMENTS
    for i in range(TAIL_SEGMENTS):
        r = tail_radius(i)
        bodies.append({"name": f"tail_{i + 1}", "class": "tail", "geoms": [capsule_z(r, seg / 2, (0, 0, seg / 2), "tail")]})
    return {
        "name": "rat-twin (synthetic sample)",
        "trunk_body": 0,
        "bodies": bodies,
        "tendons": [{"name": "spine_left", "radius": 0.0008}, {"name": "spine_right", "radius": 0.0008}],
        "feet": FEET,
        "action_labels": ["LF", "RF", "LH", "RH"],
    }


def tail_radius(i):
    return 0.003 - 0.0015 * i / (TAIL_SEGMENTS - 1)


HIPS = {  # in the trunk frame (front) or the pelvis frame (hind)
    "LF": (0.035, 0.0365, -0.017),
    "RF": (0.035, -0.0365, -0.017),
    "LH": (-0.001, 0.0425, -0.008),
    "RH": (-0.001, -0.0425, -0.008),
}
GAIT_OFFSET = {"LF": 0.0, "RH": 0.0, "RF": 0.5, "LH": 0.5}


# -- one run ----------------------------------------------------------------------------------------
def simulate(engine, speed, yaw_rate, phase0, label, terrain, times, fall_at, rng):
    """Body poses and signals of one run at the given frame times (poses as flat lists)."""
    T = GAIT_PERIOD_S
    omega = 2 * math.pi / T
    finish = terrain.get("finish_line_x_m")
    body_pos, body_quat, contacts_off, contacts, tendon_off, tendon_pts = [], [], [0], [], [0], []
    foot_h, imu_h, imu_pos, fwd = [], [], [], []
    events = []
    tail = None
    x = y = 0.0
    prev_t = times[0]
    frozen = None  # feet and tail in the trunk frame once falling
    fell_t = None
    passed = False
    out_times = []
    for t in times:
        dt = t - prev_t
        prev_t = t
        # Trunk: advance along the heading, bob twice per gait cycle, sway and roll once.
        falling = fall_at is not None and t >= fall_at
        u = smoothstep((t - fall_at) / 0.6) if falling else 0.0
        v = speed * min(1.0, t / 0.4) * (1 - u)
        heading = yaw_rate * t
        x += v * math.cos(heading) * dt
        y += v * math.sin(heading) * dt
        ph = omega * t + 2 * math.pi * phase0
        gh = 0.5 * (ground_height(terrain, x + 0.05) + ground_height(terrain, x - 0.07))
        slope = (ground_height(terrain, x + 0.05) - ground_height(terrain, x - 0.07)) / 0.12
        z = gh + STAND_HEIGHT_M + 0.0022 * math.cos(2 * ph) - u * (STAND_HEIGHT_M - 0.026)
        roll = 0.025 * math.sin(ph) + u * 1.35
        pitch = 0.015 * math.sin(2 * ph + 0.3) - math.atan(slope)
        yaw = heading + 0.03 * math.sin(ph)
        trunk_p = (x + 0.0015 * math.sin(2 * ph), y + 0.002 * math.sin(ph), z)
        trunk_q = rpy(roll, pitch, yaw)
        fwd_axis = qrot(trunk_q, (1.0, 0.0, 0.0))
        world = lambda p_local, p0=trunk_p, q0=trunk_q: add(p0, qrot(q0, p_local))
        poses = [(trunk_p, trunk_q)]
        # Head, nodding.
        head_q = qmul(trunk_q, rpy(0.0, 0.06 * math.sin(2 * ph + 1.0), 0.05 * math.sin(ph)))
        poses.append((world((0.06, 0.0, 0.004)), head_q))
        # Spine: two segments and the pelvis, bending sideways with the gait.
        bend = rpy(0.0, 0.0, 0.05 * math.sin(ph + 0.8))
        j = world((-0.046, 0.0, 0.0))
        q = trunk_q
        spine = []
        for _ in range(2):
            q = qmul(q, bend)
            c = add(j, qrot(q, (-0.006, 0.0, 0.0)))
            spine.append((c, q))
            j = add(j, qrot(q, (-0.012, 0.0, 0.0)))
        q = qmul(q, bend)
        pelvis = (add(j, qrot(q, (-0.015, 0.0, -0.004))), q)
        poses += spine + [pelvis]
        # Legs: feet planted in stance, arcs in swing; two-link IK in the plane of hip, foot and heading.
        feet_now, stance_now = [], []
        for leg in FEET:
            base_p, base_q = (trunk_p, trunk_q) if leg[1] == "F" else pelvis
            hip = add(base_p, qrot(base_q, HIPS[leg]))
            if frozen is not None:
                foot = add(trunk_p, qrot(trunk_q, frozen["feet"][leg]))
                foot = (foot[0], foot[1], max(foot[2], ground_height(terrain, foot[0]) + FOOT_R))
                stance = False
            else:
                cyc = t / T + phase0 + GAIT_OFFSET[leg]
                f = cyc - math.floor(cyc)
                sweep = speed * DUTY * T  # how far the hip moves over a planted foot
                if f < DUTY:  # stance: the foot stays where it landed while the hip passes over it
                    stance, rel, lift = True, sweep * (0.5 - f / DUTY), 0.0
                else:  # swing: forward again along an arc
                    w = (f - DUTY) / (1 - DUTY)
                    stance = False
                    rel = sweep * (0.5 - 0.5 * math.cos(math.pi * w) - 0.5)
                    lift = LIFT_M * math.sin(math.pi * w)
                fx = hip[0] + rel
                fy = hip[1] + (0.003 if leg[0] == "L" else -0.003)
                foot = (fx, fy, ground_height(terrain, fx) + FOOT_R + lift)
            d = sub(foot, hip)
            dist = math.sqrt(dot(d, d))
            reach = THIGH_M + SHANK_M - 1e-4
            if dist > reach:
                foot = add(hip, scale(d, reach / dist))
                d, dist = sub(foot, hip), reach
            dn = norm(d)
            a = (THIGH_M**2 - SHANK_M**2 + dist**2) / (2 * dist)
            b = math.sqrt(max(THIGH_M**2 - a * a, 0.0))
            bendv = sub(fwd_axis, scale(dn, dot(fwd_axis, dn)))
            bendv = norm(bendv)
            if leg[1] == "F":
                bendv = scale(bendv, -1.0)  # elbows point back, knees forward
            knee = add(add(hip, scale(dn, a)), scale(bendv, b))
            poses.append((hip, base_q))
            poses.append((hip, axis_quat(sub(hip, knee), fwd_axis)))
            poses.append((knee, axis_quat(sub(knee, foot), fwd_axis)))
            poses.append((foot, trunk_q))
            feet_now.append(foot)
            stance_now.append(stance)
        # Tail: follow-the-leader chain from the pelvis, sagging onto the ground.
        seg = TAIL_LENGTH_M / TAIL_SEGMENTS
        root = add(pelvis[0], qrot(pelvis[1], (-0.016, 0.0, -0.004)))
        if tail is None:
            tail = [add(root, (-seg * i * 0.9, 0.0, -min(seg * i, root[2] - tail_radius(0)))) for i in range(TAIL_SEGMENTS + 1)]
        new = [root]
        for i in range(1, TAIL_SEGMENTS + 1):
            dvec = norm(add(sub(tail[i], new[i - 1]), (0.0, 0.0, -0.25 * seg)))
            p = add(new[i - 1], scale(dvec, seg))
            r = tail_radius(min(i, TAIL_SEGMENTS - 1))
            floor = ground_height(terrain, p[0]) + r
            if p[2] < floor:
                p = (p[0], p[1], floor)
                dvec = norm(sub(p, new[i - 1]))
                p = add(new[i - 1], scale(dvec, seg))
                p = (p[0], p[1], max(p[2], floor - 0.0003))
            new.append(p)
        tail = new
        tail_contacts = []
        for i in range(TAIL_SEGMENTS):
            a_, b_ = tail[i], tail[i + 1]
            poses.append((a_, axis_quat(sub(b_, a_), fwd_axis)))
            mid = scale(add(a_, b_), 0.5)
            gz = ground_height(terrain, mid[0])
            if mid[2] - tail_radius(i) - gz < 0.0006:
                tail_contacts.append((mid[0], mid[1], gz))
        # Falling: freeze the feet in the trunk frame.
        if falling and frozen is None:
            frozen = {"feet": {leg: qrot(qconj(trunk_q), sub(feet_now[i], trunk_p)) for i, leg in enumerate(FEET)}}
        # Record.
        for p, q in poses:
            body_pos.extend(p)
            body_quat.extend(q)
        for i, foot in enumerate(feet_now):
            if stance_now[i]:
                contacts.append((foot[0], foot[1], foot[2] - FOOT_R))
        if falling and u > 0.7:
            contacts.append(world((0.0, 0.0115, -0.02)))
        contacts.extend(tail_contacts)
        contacts_off.append(len(contacts))
        for side in (1, -1):
            for (bp, bq), local in ((poses[0], (-0.03, 0.009, 0.02)), (spine[0], (0.0, 0.009, 0.013)), (spine[1], (0.0, 0.009, 0.013)), (pelvis, (0.01, 0.009, 0.013))):
                tendon_pts.append(add(bp, qrot(bq, (local[0], side * local[1], local[2]))))
            tendon_off.append(len(tendon_pts))
        foot_h.extend(f[2] for f in feet_now)
        imu_h.append(trunk_p[2])
        imu_pos.extend(trunk_p)
        fwd.append(trunk_p[0])
        out_times.append(t)
        if finish is not None and not passed and trunk_p[0] >= finish:
            passed = True
            events.append({"t": round(t, 6), "kind": "passed", "text": f"forward distance {finish} m"})
        if falling and fell_t is None and trunk_p[2] < 0.03:
            fell_t = t
            events.append({"t": round(t, 6), "kind": "fell", "text": f"IMU height {trunk_p[2]:.3f} m < 0.03 m"})
        if fell_t is not None and t >= fell_t + 0.3:
            break  # the episode ends when the robot has fallen
    nf = len(out_times)
    n_steps = int(math.floor((out_times[-1] + 1e-9) / RL_STEP_S)) + 1
    action_times = [round(k * RL_STEP_S, 6) for k in range(n_steps)]
    actions = []
    for k in range(n_steps):
        for d in range(4):
            actions.append(1.0 + 0.18 * math.sin(0.21 * k + 1.3 * d + 3 * phase0) + rng.gauss(0.0, 0.02))
    x0 = fwd[0]
    return {
        "engine": engine,
        "label": label,
        "frame_times": [round(t, 6) for t in out_times],
        "body_pos": pack_f32(body_pos),
        "body_quat": pack_i16(body_quat, 1 / 32767),
        "tendon_offsets": pack_u32(tendon_off),
        "tendon_points": pack_f32([c for p in tendon_pts for c in p]),
        "contact_offsets": pack_u32(contacts_off),
        "contact_points": pack_f32([c for p in contacts for c in p]),
        "foot_heights": pack_f32(foot_h),
        "imu_height": pack_f32(imu_h),
        "imu_pos": pack_f32(imu_pos),
        "forward_distance": pack_f32([v - x0 for v in fwd]),
        "action_times": action_times,
        "actions": pack_f32(actions),
        "events": events,
        "summary": {
            "forward distance (m)": round(fwd[-1] - x0, 3),
            "frames": nf,
            "mean speed (m/s)": round((fwd[-1] - x0) / max(out_times[-1] - out_times[0], 1e-9), 3),
        },
    }


# -- packing ------------------------------------------------------------------------------------------
PLAIN = False  # --plain: every array as a plain JSON list (the other encoding the format allows)


def _pack(fmt, values, dtype, scale=None):
    if PLAIN:
        return [round(v, 7) if isinstance(v, float) else v for v in values]
    obj = {"dtype": dtype}
    if scale is not None:
        obj["scale"] = scale
    obj["b64"] = base64.b64encode(struct.pack(f"<{len(values)}{fmt}", *values)).decode("ascii")
    return obj


def pack_f32(values):
    return _pack("f", values, "f32")


def pack_u32(values):
    return _pack("I", values, "u32")


def pack_i16(values, scale):
    return _pack("h", [max(-32767, min(32767, round(v / scale))) for v in values], "i16", scale)


# -- the recording and the page -------------------------------------------------------------------------
def make_recording(engines=("mujoco", "rapier", "pybullet"), duration=200 * RL_STEP_S, fps=30.0, terrain="flat", fall=True, seed=0):
    rng = random.Random(seed)
    terr = load_terrain(terrain)
    n = int(round(duration * fps)) + 1
    times = [k / fps for k in range(n)]
    runs = []
    for i, name in enumerate(engines):
        speed, yaw_rate, phase0, label = ENGINES.get(name, (0.15 - 0.03 * i, 0.004 * i, 0.1 * i, name))
        fall_at = 14.5 if fall and i == len(engines) - 1 and len(engines) > 1 and duration > 15.5 else None
        runs.append(simulate(name, speed, yaw_rate, phase0, label, terr, times, fall_at, rng))
    return {
        "format": FORMAT,
        "meta": {
            "title": f"Synthetic sample: kinematic trot on {terr['name']}",
            "policy": "synthetic kinematic trot (viewer/tools/make_sample.py)",
            "terrain": terr["name"],
            "seed": seed,
            "frame_rate_hz": fps,
            "source_dt_s": 0.002,
            "rl_step_s": RL_STEP_S,
            "rl_steps": int(round(duration / RL_STEP_S)),
            "duration_s": round((n - 1) / fps, 6),
            "generator": "viewer/tools/make_sample.py",
        },
        "terrain": terr,
        "model": build_model(),
        "runs": runs,
    }


def recording_json(rec):
    return json.dumps(rec, separators=(",", ":"), allow_nan=False)


def make_page(template, rec_json):
    """The substitution rule of viewer/README.md: the marker, once, becomes the escaped JSON."""
    if template.count(MARKER) != 1:
        raise ValueError(f"the template must contain {MARKER} exactly once")
    return template.replace(MARKER, rec_json.replace("<", "\\u003c"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="the page to write (HTML)")
    ap.add_argument("--json", help="also write the recording here")
    ap.add_argument("--engines", default="mujoco,rapier,pybullet")
    ap.add_argument("--duration", type=float, default=200 * RL_STEP_S, help="seconds (default 200 RL steps = 18.8 s)")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--terrain", default="flat", help="a terrain of models/terrains/ (default flat)")
    ap.add_argument("--no-fall", action="store_true", help="every run lasts the whole duration")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--template", default=str(TEMPLATE))
    ap.add_argument("--plain", action="store_true", help="plain JSON arrays instead of packed base64 ones")
    args = ap.parse_args()
    global PLAIN
    PLAIN = args.plain
    rec = make_recording(args.engines.split(","), args.duration, args.fps, args.terrain, not args.no_fall, args.seed)
    text = recording_json(rec)
    if args.json:
        pathlib.Path(args.json).write_text(text)
    page = make_page(pathlib.Path(args.template).read_text(encoding="utf-8"), text)
    pathlib.Path(args.out).write_text(page, encoding="utf-8")
    frames = [len(r["frame_times"]) for r in rec["runs"]]
    print(f"make_sample: {args.out}: {len(page.encode())} bytes, {len(rec['runs'])} runs x {frames} frames x {len(rec['model']['bodies'])} bodies")
    return 0


if __name__ == "__main__":
    sys.exit(main())
