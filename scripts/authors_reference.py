#!/usr/bin/env python3
"""Reference harness: the authors' published MuJoCo model driven by their open-loop trot.

The robot model and scenes are the authors' (read at run time from a checkout of their repository,
given with --authors; nothing of theirs is stored in this project). The controller, the episode
protocol, the start noise, the variants and every figure are this project's own code, written from
the facts in docs/authors-model.md.

Protocol of one episode (as their `RatEnv/RL_wrapper3_Connect.py` does it):

1. the model at its compiled reference pose (trunk 0.1 m up) plus the start noise of `seed`;
2. 500 physics steps holding the stand command (m1 = 0; m2 = 1.5 rad front, -1.2 rad hind);
3. one time cluster (47 physics steps) at action a inside their reset, then `--rl-steps` (200)
   clusters at a, the foot targets following their parametric half-ellipses; dt = 2 ms;
4. the episode ends early when the IMU site is below 0.04 m at the end of a cluster (their test).

The gait starts at the end of the stand; distances are the IMU's forward progress from there.

Usage (the project venv has mujoco and numpy):

    .venv/bin/python scripts/authors_reference.py --authors /path/to/Rat_RL_SB3 \
        [--terrains flat,planks,uphill,logs,stairs] [--starts 10] [--variant NAME ...] \
        [--json OUT.json] [--trace-dir DIR] [--describe FACTS.json]

`--variant` is repeatable; each variant is run on its own (the published model is `published`).
`--list-variants` prints them. Frames in every figure: REP 103 (x forward, y left, z up), SI units.
`--combine RUN.json ... --json OUT` merges the outputs of several runs into one file.

Trace (`--trace-dir`, one `<variant>_<terrain>_s<seed>.npz` per episode, every physics step of the
stand and the gait, in *their* world frame: x left, y backward, z up): t, phase (-1 stand, else the
cluster index), imu_pos, imu_quat (trunk), imu_vel (world), imu_gyro (trunk), foot (foot sites,
LF RF LH RH), hip (m1 axis points), base_xmat (leg servo-block frames), ten (all tendon lengths),
touch (their touch sensors), ground_force (normal force from the world on each foot, the tail, the
rest), ctrl, clip, qpos (+ qpos_names, tendon_names, actuator_names), states (their 12-value state
per cluster) and gait_start (index of the first gait sample).
"""
import argparse
import glob
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import tomllib

import mujoco
import numpy as np

# --------------------------------------------------------------------------------------------
# Their scenes and our terrain names.
SCENES = {
    "flat": "dynamic_4l_t3.xml",
    "planks": "Scenario1_Planks.xml",
    "uphill": "Scenario2_Uphill.xml",
    "logs": "Scenario3_Logs.xml",
    "stairs": "Scenario4_Stairs.xml",
}
LEGS = ("fl", "fr", "rl", "rr")  # their suffixes: LF, RF, LH, RH
LEG_LABEL = {"fl": "LF", "fr": "RF", "rl": "LH", "rr": "RH"}

# Their world has x to the robot's left, y backward, z up. REP 103 = P @ theirs.
P_REP = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

# Episode protocol (their wrapper).
DT = 0.002
STAND_STEPS = 500
STAND_CMD = {"fl": (0.0, 1.5), "fr": (0.0, 1.5), "rl": (0.0, -1.2), "rr": (0.0, -1.2)}
N_DIV = 8
F_CYC = 0.67
FALL_Z = 0.04
# Start noise (our evaluation noise), uniform.
NOISE_XY_M, NOISE_YAW_RAD, NOISE_HINGE_RAD = 0.002, 0.02, 0.01


def steps_per_cycle(dt=DT, f=F_CYC, ndiv=N_DIV):
    """Their rounding: int(1 / (dt f) / 2) rounded up to a multiple of ndiv (373 -> 376)."""
    n = int(1.0 / (dt * f) / 2.0)
    cluster = n // ndiv + 1
    return cluster * ndiv, cluster


# --------------------------------------------------------------------------------------------
# Model preparation: a private copy of their models/ with placeholders for absent meshes.

def _placeholder_stl():
    """A 1-unit tetrahedron as binary STL (visual placeholder; every missing mesh is massless)."""
    v = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    out = bytearray(80) + struct.pack("<I", len(faces))
    for f in faces:
        out += struct.pack("<3f", 0.0, 0.0, 0.0)
        for i in f:
            out += struct.pack("<3f", *v[i])
        out += struct.pack("<H", 0)
    return bytes(out)


def prepare_models(authors):
    src = os.path.join(authors, "models")
    if not os.path.isdir(src):
        sys.exit(f"no models/ directory under {authors}")
    tmp = tempfile.mkdtemp(prefix="authors_models_")
    dst = os.path.join(tmp, "models")
    shutil.copytree(src, dst)
    missing = []
    for xml in glob.glob(os.path.join(dst, "**", "*.xml"), recursive=True):
        for rel in re.findall(r'file="([^"]+\.stl)"', open(xml, encoding="utf-8").read()):
            p = os.path.join(dst, rel)
            if not os.path.exists(p):
                os.makedirs(os.path.dirname(p), exist_ok=True)
                open(p, "wb").write(_placeholder_stl())
                missing.append(rel)
    return tmp, dst, sorted(set(missing))


def authors_commit(authors):
    try:
        return subprocess.run(["git", "-C", authors, "rev-parse", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


# --------------------------------------------------------------------------------------------
# Their foot curve and leg inverse kinematics, re-derived.
#
# Leg plane of the controller: u along the body's backward axis, w up, origin at the hip (the
# m1 axis). Target at phase t (parametric): (u, w) = C + a (Rx cos t, Ry sin t), Ry = swing height
# for t in [0, pi), stance depth for t in [pi, 2 pi); then rotated by the tilt about the hip.

CURVE = {  # centre (u, w), Rx, Ry swing, Ry stance, tilt (rad, positive turns u towards w)
    "F": ((0.0, -0.045), 0.03, 0.01, 0.005, math.radians(-2.0)),
    "H": ((0.0, -0.050), 0.03, 0.01, 0.005, math.radians(5.0)),
}
# Their IK parameters (RatEnv/RL_Controller.py): lr0, reel radius, thigh l1, hip-to-pickup on the
# shank l2, shank l3, foot l4, fixed ankle bend alpha.
LEGPAR = {
    "F": dict(lr0=0.033, rp=0.008, l1=0.0295, l2=0.0145, l3=0.0225, l4=0.0145, alpha=math.radians(23)),
    "H": dict(lr0=0.032, rp=0.008, l1=0.0317, l2=0.020, l3=0.0305, l4=0.0205, alpha=math.radians(73)),
}


def _acos_or_none(c):
    return None if c < -1.0 or c > 1.0 else math.acos(c)


class LegIK:
    """Target foot point (u back, w up; hip-relative) -> (m1, m2) servo commands, their way.

    The knee-to-foot chord la joins the shank l3 and the foot l4 bent by alpha at the ankle; beta is
    its angle to the shank. With the hip-to-foot distance lt, the triangle (l1, la, lt) gives the
    thigh angle from the downward vertical (m1) and the knee angle; m2 winds the reel so that the
    straight hip-to-pickup distance OB equals lr0 + rp m2. Hind legs: the knee bends the other way
    and both commands change sign.
    """

    def __init__(self, kind):
        p = LEGPAR[kind]
        self.hind = kind == "H"
        self.l1, self.l2, self.lr0, self.rp = p["l1"], p["l2"], p["lr0"], p["rp"]
        l3, l4 = p["l3"], p["l4"]
        self.la = math.sqrt(l3 * l3 + l4 * l4 + 2.0 * l3 * l4 * math.cos(p["alpha"]))
        self.beta = math.acos((self.la ** 2 + l3 * l3 - l4 * l4) / (2.0 * self.la * l3))

    def __call__(self, u, w):
        l1, la = self.l1, self.la
        lt = math.hypot(u, w)
        knee = _acos_or_none((l1 * l1 + la * la - lt * lt) / (2.0 * l1 * la))
        hip_in = _acos_or_none((l1 * l1 + lt * lt - la * la) / (2.0 * l1 * lt))
        if knee is None or hip_in is None:
            return None
        if u == 0.0:
            direction = 0.0 if w < 0.0 else -math.pi
        else:
            direction = math.copysign(math.acos(-w / lt), u)
        if self.hind:
            k = knee - self.beta
            th1 = hip_in - direction
            bu = l1 * math.sin(th1) + self.l2 * math.sin(k - th1)
            bw = -l1 * math.cos(th1) + self.l2 * math.cos(k - th1)
        else:
            k = knee + self.beta
            th1 = hip_in + direction
            bu = l1 * math.sin(th1) - self.l2 * math.sin(k + th1)
            bw = -l1 * math.cos(th1) + self.l2 * math.cos(k + th1)
        q2 = (math.hypot(bu, bw) - self.lr0) / self.rp
        return (-th1, -q2) if self.hind else (th1, q2)


def curve_point(kind, t, a, timing="parametric", polar_scale=1.0):
    """Hip-relative target (u back, w up) at phase t in [0, 2 pi), before the tilt."""
    (cu, cw), rx, ry_up, ry_down, _ = CURVE[kind]
    ry = ry_up if t < math.pi else ry_down
    if timing == "parametric":
        return cu + a * rx * math.cos(t), cw + a * ry * math.sin(t)
    # Eq. 7 of the paper: t is the polar angle about the centre, rho = a B(t), with B the polar
    # radius of the half-ellipse (the boundary the curve at a = 1 degenerates into).
    c, s = math.cos(t), math.sin(t)
    b = 1.0 / math.sqrt((c / rx) ** 2 + (s / ry) ** 2)
    rho = polar_scale * a * b
    return cu + rho * c, cw + rho * s


class Trot:
    """Their open-loop trot: phase offsets (LF, RF, LH, RH) = (0, pi, pi, 0) as whole steps."""

    def __init__(self, n_cycle, timing="parametric", polar_scale=1.0, spine_deg=0.0):
        self.n = n_cycle
        self.offsets = [int(n_cycle * ph / (2.0 * math.pi)) for ph in (0.0, math.pi, math.pi, 0.0)]
        self.timing, self.polar_scale = timing, polar_scale
        self.ik = {"F": LegIK("F"), "H": LegIK("H")}
        self.spine_amp = math.radians(spine_deg)
        self.step = 0
        self.unreachable = 0

    def reset(self):
        self.step = 0

    def targets(self, a):
        """Commands for this physics step (then the phase advances by one step).

        Returns {leg: (m1, m2)} and (tail, spine) servo commands.
        """
        out = {}
        for i, leg in enumerate(LEGS):
            kind = "F" if i < 2 else "H"
            k = (self.step + self.offsets[i]) % self.n
            t = 2.0 * math.pi * k / self.n
            u, w = curve_point(kind, t, a[i], self.timing, self.polar_scale)
            tilt = CURVE[kind][4]
            ut = math.cos(tilt) * u - math.sin(tilt) * w
            wt = math.cos(tilt) * w + math.sin(tilt) * u
            q = self.ik[kind](ut, wt)
            if q is None:  # their code would fail here; the previous command is held instead
                self.unreachable += 1
            out[leg] = q
        spine = tail = 0.0
        if self.spine_amp:
            # Training scripts' option: spine = A cos(2 pi k / n), tail = -pi cos(...) (the tail servo
            # clips it at its +-1.57 rad range); phase 0 when the left hind leg is at t = pi.
            k = self.step % self.n
            spine = self.spine_amp * math.cos(2.0 * math.pi * k / self.n)
            tail = -spine * math.pi / self.spine_amp
        self.step = (self.step + 1) % self.n
        return out, (tail, spine)


# --------------------------------------------------------------------------------------------
# Variants: edits of the loaded spec (structure) or compiled model (numbers), or of the control.

TAIL_BODIES = ["tail", "servo_tail"] + [f"tail_t{i}" for i in range(1, 20)]
SPINE_JOINTS = ["t2", "t3", "t4", "hip"]
KNEES = [f"knee1_{l}" for l in LEGS]
ANKLES = [f"ankle_{l}" for l in LEGS]
LEG_TENDONS = [f"m2_tendon_{l}" for l in LEGS]


def _v_tail_collisions_off(spec):
    for g in spec.geoms:
        if g.parent.name in TAIL_BODIES:
            g.contype = 0
            g.conaffinity = 0


def _v_tail_contact_masks(tail_ct, tail_ca):
    def edit(spec):
        for g in spec.geoms:
            if g.parent.name in TAIL_BODIES and g.contype:
                g.contype = tail_ct
                g.conaffinity = tail_ca
    return edit


def _v_tail_coarse(n_caps):
    """Rigid tail whose 19 segment capsules are replaced (for contacts) by n_caps capsules on the
    tail base body along the same centre line, radius the mean of the segments they replace."""
    def edit(spec):
        _v_delete_joints({f"tail_t{i}" for i in range(1, 20)} | {"m1_tail"}, {"m1_tail"})(spec)
        ref = spec.copy().compile()
        dd = mujoco.MjData(ref)
        mujoco.mj_kinematics(ref, dd)
        tb = ref.body("tail").id
        rt, pt = dd.xmat[tb].reshape(3, 3), dd.xpos[tb]
        ends, radii = [], []
        for i in range(1, 20):
            gid = ref.geom(f"tail_t{i}").id
            c, r3 = dd.geom_xpos[gid], dd.geom_xmat[gid].reshape(3, 3)
            h = ref.geom_size[gid, 1]
            a, b = c - h * r3[:, 2], c + h * r3[:, 2]
            ends.append((rt.T @ (a - pt), rt.T @ (b - pt)))
            radii.append(ref.geom_size[gid, 0])
        for g in spec.geoms:
            if re.fullmatch(r"tail_t\d+", g.name or ""):
                g.contype = 0
                g.conaffinity = 0
        groups = np.array_split(np.arange(19), n_caps)
        body = spec.body("tail")
        for k, grp in enumerate(groups):
            a, b = ends[grp[0]][0], ends[grp[-1]][1]
            body.add_geom(name=f"tail_coarse{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                          fromto=list(a) + list(b), size=[float(np.mean([radii[i] for i in grp])), 0, 0],
                          mass=0.0, contype=1, conaffinity=1)
    return edit


def _v_delete_joints(names, actuators=()):
    def edit(spec):
        for a in list(spec.actuators):
            if a.name in actuators:
                spec.delete(a)
        for s in list(spec.sensors):
            if s.name in actuators:
                spec.delete(s)
        for j in list(spec.joints):
            if j.name in names:
                spec.delete(j)
    return edit


def _v_tail_segments(k):
    """Keep k of the 19 tail joints (evenly spaced), each with the series stiffness and damping of
    the 19/k joints it stands for; the other segments are welded to their neighbour."""
    keep = set(int(round(i * 19.0 / k)) + 1 for i in range(k))
    n = 19.0 / k

    def edit(spec):
        for j in list(spec.joints):
            m = re.fullmatch(r"tail_t(\d+)", j.name)
            if not m:
                continue
            if int(m.group(1)) in keep:
                j.stiffness[0] = j.stiffness[0] / n
                j.damping[0] = j.damping[0] / n
            else:
                spec.delete(j)
    return edit


def _m_scale_joint(names, field, factor):
    def edit(m):
        for n in names:
            j = m.joint(n)
            if field == "stiffness":
                m.jnt_stiffness[j.id] *= factor
            elif field == "damping":
                m.dof_damping[m.jnt_dofadr[j.id]] *= factor
    return edit


def _m_tendon_solref(timeconst):
    def edit(m):
        for n in LEG_TENDONS:
            m.tendon_solref_lim[m.tendon(n).id, 0] = timeconst
    return edit


def _s_hind_shank_radius(r):
    def edit(spec):
        for l in ("rl", "rr"):
            spec.geom(f"leg2_{l}").size[0] = r
    return edit


def _m_mj21_contacts(m):
    """MuJoCo 2.1 (their version) had no o_friction: with the override flag on, solref, solimp and
    margin of every contact come from <option>, but friction from the geoms (max of the pair)."""
    m.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_OVERRIDE)
    m.geom_solref[:] = m.opt.o_solref
    m.geom_solimp[:] = m.opt.o_solimp
    m.geom_margin[:] = m.opt.o_margin


def _m_noslip_off(m):
    m.opt.noslip_iterations = 0


def _s_tendons_off(names):
    def edit(spec):
        for t in list(spec.tendons):
            if t.name in names:
                spec.delete(t)
    return edit


VARIANTS = {
    "published": dict(doc="the published model, as MuJoCo 3.x compiles it"),
    "tail_collisions_off": dict(spec=_v_tail_collisions_off,
                                doc="no contacts for the tail base, its servo and the 19 segments"),
    "tail_ground_contacts_off": dict(spec=_v_tail_contact_masks(2, 2),
                                     doc="the tail collides with itself only (not the ground or legs)"),
    "tail_self_contacts_off": dict(spec=_v_tail_contact_masks(1, 0),
                                   doc="the tail collides with the ground and legs, not itself"),
    "tail_coarse4": dict(spec=_v_tail_coarse(4),
                         doc="rigid tail; its 19 segment capsules replaced by 4 capsules (contacts)"),
    "leg_armature_off": dict(model=lambda m: [m.dof_armature.__setitem__(m.jnt_dofadr[m.joint(n).id], 0.0)
                                              for n in KNEES + ANKLES],
                             doc="knee and ankle armature 6.5e-5 -> 0"),
    "knee_springs_x10": dict(model=_m_scale_joint(KNEES, "stiffness", 10.0),
                             doc="knee spring stiffness x10"),
    "ankle_springs_x10": dict(model=_m_scale_joint(ANKLES, "stiffness", 10.0),
                              doc="ankle spring stiffness x10"),
    "tendon_limit_stiff": dict(model=_m_tendon_solref(0.004),
                               doc="leg tendon length limit solreflimit (0.004, 1): 5x stiffer"),
    "spine_stiff_x100": dict(model=_m_scale_joint(SPINE_JOINTS, "stiffness", 100.0),
                             doc="spine joints t2, t3, t4, hip: stiffness x100"),
    "hind_shank_r2": dict(spec=_s_hind_shank_radius(0.002),
                          doc="hind shank capsule radius 9 mm -> 2 mm"),
    "polar_timing": dict(timing="polar", doc="eq. 7: uniform polar angle, rho = a B(theta)"),
    "spine_osc": dict(spine_deg=30.0,
                      doc="training scripts' 30 deg spine oscillation with tail counter-swing"),
    "mj21_contacts": dict(model=_m_mj21_contacts,
                          doc="MuJoCo 2.1 override semantics: contact friction from the geoms"),
    "noslip_off": dict(model=_m_noslip_off, doc="noslip_iterations 0 (engines without noslip)"),
    "head_rigid": dict(spec=_v_delete_joints({"neck", "head"}, {"neck", "head"}),
                       doc="neck and head joints removed: the head is part of the trunk"),
    "spine_rigid": dict(spec=_v_delete_joints(set(SPINE_JOINTS) | {"m_ss"}, {"spine"}),
                        doc="spine joints and spine servo removed: one rigid trunk"),
    "tail_rigid": dict(spec=_v_delete_joints({f"tail_t{i}" for i in range(1, 20)} | {"m1_tail"},
                                             {"m1_tail"}),
                       doc="all tail joints and the tail servo removed: a rigid tail"),
    "tail_5seg": dict(spec=_v_tail_segments(5), doc="5 tail joints with series stiffness"),
    "tail_2seg": dict(spec=_v_tail_segments(2), doc="2 tail joints with series stiffness"),
    "tail_tendons_off": dict(spec=_s_tendons_off({"m1_tail_tendon1", "m1_tail_tendon2"}),
                             doc="the tail's two servo tendons removed"),
    "lumped_trunk": dict(spec=_v_delete_joints(
        {"neck", "head", "m_ss", "m1_tail"} | set(SPINE_JOINTS) | {f"tail_t{i}" for i in range(1, 20)},
        {"neck", "head", "spine", "m1_tail"}),
        doc="head, spine and tail all rigid: the trunk is one body (legs unchanged)"),
    "tendon_penalty": dict(penalty=True,
                           doc="leg tendon limits replaced by a unilateral penalty force (the "
                               "emulation an engine without tendons would use)"),
}


# --------------------------------------------------------------------------------------------
# The tendon emulation used by the `tendon_penalty` variant.

def tendon_jacobian(m, d, t):
    """Dense row of the tendon Jacobian dL/dq (MuJoCo 3.x stores it sparse)."""
    row = np.zeros(m.nv)
    if d.ten_J.ndim == 2:
        row[:] = d.ten_J[t]
        return row
    adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
    row[m.ten_J_colind[adr:adr + nnz]] = d.ten_J[adr:adr + nnz]
    return row


class TendonPenalty:
    """Unilateral spring-damper on the tendon length, applied as joint torques J^T f.

    Matches MuJoCo's soft limit in statics: MuJoCo's limit force is d (F_ext + m_eff (k x + b v)) with
    k = 1 / (dmax^2 tc^2 zeta^2), b = 2 / (dmax tc); its static deflection under a load F is
    x = (1 - d) F / (d m_eff k). The penalty uses K = m_eff k d / (1 - d) (same deflection) and the
    critical damping B = 2 sqrt(K m_eff); m_eff = 1 / (J M^-1 J^T) is computed at every step here
    (an engine without it would use a constant from docs/authors-model.md). The elastic term
    saturates at a stretch of `x_sat` (3 mm, 3 times MuJoCo's impedance width and about 4 times the
    largest stretch of the native limit on the trot): the reference pose starts 4-10 mm past the
    limits, where the unsaturated penalty (about 100 N) spins the 0.4 N m reels round.
    """

    x_sat = 0.003

    def __init__(self, m, names):
        self.ids = [m.tendon(n).id for n in names]
        self.lmax = [m.tendon_range[i, 1] for i in self.ids]
        tc, zeta = m.tendon_solref_lim[self.ids[0]]
        dmax = m.tendon_solimp_lim[self.ids[0], 1]
        self.k = 1.0 / (dmax * dmax * tc * tc * zeta * zeta)
        self.d = dmax
        for i in self.ids:
            m.tendon_limited[i] = 0
        self.minv = np.zeros(m.nv)
        self.meff_log = []

    def apply(self, m, d):
        d.qfrc_applied[:] = 0.0
        for i, lmax in zip(self.ids, self.lmax):
            x = d.ten_length[i] - lmax
            if x <= 0.0:
                continue
            j = tendon_jacobian(m, d, i)
            mujoco.mj_solveM(m, d, self.minv.reshape(1, -1), j.reshape(1, -1))
            meff = 1.0 / float(j @ self.minv)
            kk = meff * self.k * self.d / (1.0 - self.d)
            bb = 2.0 * math.sqrt(kk * meff)
            v = float(j @ d.qvel)
            f = max(0.0, kk * min(x, self.x_sat) + bb * v)
            d.qfrc_applied[:] -= f * j
            self.meff_log.append(meff)


# --------------------------------------------------------------------------------------------
# Building, noise, episodes.

def _s_rf_servo_mirrored(spec):
    """Mirror the RF servo block's box (and so its COM) to the right side, as the LF one."""
    g = spec.geom("servo_box_fr")
    g.pos = [-g.pos[0], g.pos[1], g.pos[2]]


def _s_hind_frames_level(spec):
    """Level the hind legs' servo-block frames with the torso (their pitch is 4.9 deg nose-up): the
    frames `rl`, `rr` turned by a further 4.9 deg about the lateral axis."""
    for n in ("rl", "rr"):
        b = spec.body(n)
        b.alt.euler = [14.9, 0.0, 0.0]  # degrees about their x axis (10 in the published model)


VARIANTS["rf_servo_mirrored"] = dict(spec=_s_rf_servo_mirrored,
                                     doc="the RF servo block mirrored to the right (their model has it "
                                         "on the centre line)")
VARIANTS["hind_frames_level"] = dict(spec=_s_hind_frames_level,
                                     doc="hind leg frames level with the torso instead of 4.9 deg "
                                         "nose-up (so the hind curve's +5 deg tilt is in the trunk frame)")
VARIANTS["twin_candidate"] = dict(
    spec=[_v_delete_joints({"neck", "head", "m_ss"} | set(SPINE_JOINTS), {"neck", "head", "spine"}),
          _v_tail_coarse(4)],
    penalty=True,
    doc="the proposed engine-neutral twin: one rigid trunk (head, spine, tail), 4 tail capsules, "
        "tendon limits as penalty forces")
VARIANTS["twin_candidate_noslip_off"] = dict(
    spec=VARIANTS["twin_candidate"]["spec"], penalty=True, model=_m_noslip_off,
    doc="twin_candidate without noslip iterations")


def _as_list(f):
    return [] if f is None else (list(f) if isinstance(f, (list, tuple)) else [f])


def build(models_dir, terrain, variant):
    v = VARIANTS[variant]
    spec = mujoco.MjSpec.from_file(os.path.join(models_dir, SCENES[terrain]))
    for f in _as_list(v.get("spec")):
        f(spec)
    m = spec.compile()
    for f in _as_list(v.get("model")):
        f(m)
    return m


class Ids:
    def __init__(self, m):
        self.imu = m.site("imu").id
        self.trunk = m.body("mouse").id
        self.foot = [m.site(f"foot_s_{l}").id for l in LEGS]
        self.hip = [m.body(f"main_leg_{l}").id for l in LEGS]  # origin on the m1 axis
        self.base = [m.body_parentid[m.body(f"main_leg_{l}").id] for l in LEGS]
        self.ten = [m.tendon(n).id for n in LEG_TENDONS]
        self.ten_max = np.array([m.tendon_range[i, 1] for i in self.ten])
        self.touch = [m.sensor(f"{l}_t1").id for l in LEGS]
        self.touch_adr = [m.sensor_adr[i] for i in self.touch]
        self.act = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in range(m.nu)}
        self.ctrl_lo = m.actuator_ctrlrange[:, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[:, 1].copy()
        self.hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        self.free_qadr = m.jnt_qposadr[m.joint("rail").id]
        # Contact categories per geom: 0..3 the feet (foot and ankle capsules of LF, RF, LH, RH),
        # 4 the tail (base, servo, segments), 5 any other robot geom, -1 the world.
        cat = np.full(m.ngeom, 5, dtype=np.int64)
        robot_root = m.body("mouse").id
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            if m.body_rootid[b] != robot_root:
                cat[g] = -1
                continue
            bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or ""
            if bname in TAIL_BODIES:
                cat[g] = 4
            for i, leg in enumerate(LEGS):
                if bname == f"foot_{leg}":
                    cat[g] = i
        self.geom_cat = cat


def apply_start_noise(m, d, ids, seed):
    """Uniform noise: x, y of the trunk (+-2 mm), yaw (+-0.02 rad), every hinge (+-0.01 rad).

    Draw order from numpy.random.default_rng(seed).uniform(-1, 1, 3 + n_hinges): x, y, yaw, then
    the hinges in joint order.
    """
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, 3 + len(ids.hinges))
    a = ids.free_qadr
    d.qpos[a] += NOISE_XY_M * u[0]
    d.qpos[a + 1] += NOISE_XY_M * u[1]
    yaw = NOISE_YAW_RAD * u[2]
    q = d.qpos[a + 3:a + 7].copy()
    dq = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, dq, q)
    d.qpos[a + 3:a + 7] = out
    for k, j in enumerate(ids.hinges):
        d.qpos[m.jnt_qposadr[j]] += NOISE_HINGE_RAD * u[3 + k]


def set_ctrl(d, ids, legs, tail_spine, hold):
    for leg in LEGS:
        q = legs.get(leg)
        if q is None:
            q = hold[leg]
        hold[leg] = q
        d.ctrl[ids.act[f"m1_{leg}"]] = q[0]
        d.ctrl[ids.act[f"m2_{leg}"]] = q[1]
    tail, spine = tail_spine
    if "m1_tail" in ids.act:
        d.ctrl[ids.act["m1_tail"]] = tail
    if "spine" in ids.act:
        d.ctrl[ids.act["spine"]] = spine
    for n in ("neck", "head"):
        if n in ids.act:
            d.ctrl[ids.act[n]] = 0.0


class Recorder:
    """Per physics step samples (their frame; converted when figures are made)."""
    FIELDS = ("t", "phase", "imu_pos", "imu_quat", "imu_vel", "imu_gyro", "foot", "hip",
              "base_xmat", "ten", "touch", "ctrl", "clip", "ground_force")

    def __init__(self, m, n):
        self.n = 0
        self.t = np.zeros(n)
        self.phase = np.zeros(n, dtype=np.int32)  # -1 stand, k >= 0: cluster index
        self.imu_pos = np.zeros((n, 3))
        self.imu_quat = np.zeros((n, 4))
        self.imu_vel = np.zeros((n, 3))
        self.imu_gyro = np.zeros((n, 3))
        self.foot = np.zeros((n, 4, 3))
        self.hip = np.zeros((n, 4, 3))
        self.base_xmat = np.zeros((n, 4, 9))
        self.ten = np.zeros((n, m.ntendon))
        self.touch = np.zeros((n, 4))
        self.ctrl = np.zeros((n, m.nu))
        self.clip = np.zeros(n, dtype=bool)
        # normal force of the world on: the four feet, the tail, the rest of the robot (N)
        self.ground_force = np.zeros((n, 6))

    def push(self, m, d, ids, phase, sens):
        i = self.n
        self.t[i] = d.time
        self.phase[i] = phase
        self.imu_pos[i] = d.site_xpos[ids.imu]
        self.imu_quat[i] = d.xquat[ids.trunk]
        self.imu_vel[i] = sens["vel"]
        self.imu_gyro[i] = sens["gyro"]
        self.foot[i] = d.site_xpos[ids.foot]
        self.hip[i] = d.xpos[ids.hip]
        self.base_xmat[i] = d.xmat[ids.base]
        self.ten[i] = d.ten_length
        self.touch[i] = d.sensordata[ids.touch_adr]
        self.ctrl[i] = d.ctrl
        self.clip[i] = bool(np.any(d.ctrl < ids.ctrl_lo - 1e-12) or np.any(d.ctrl > ids.ctrl_hi + 1e-12))
        if d.ncon:
            gg = d.contact.geom
            c1, c2 = ids.geom_cat[gg[:, 0]], ids.geom_cat[gg[:, 1]]
            with_world = (c1 < 0) ^ (c2 < 0)
            if with_world.any():
                part = np.where(c1 < 0, c2, c1)[with_world]
                fn = d.efc_force[d.contact.efc_address[with_world]]
                np.add.at(self.ground_force[i], part, np.maximum(fn, 0.0))
                # a penetrating contact with zero force still counts as touching
                np.add.at(self.ground_force[i], part, 1e-12)
        self.n += 1

    def arrays(self):
        return {f: getattr(self, f)[: self.n] for f in self.FIELDS}


def run_episode(m, seed, a=1.0, rl_steps=200, variant="published", trace_qpos=False):
    v = VARIANTS[variant]
    d = mujoco.MjData(m)
    ids = Ids(m)
    mujoco.mj_resetData(m, d)
    apply_start_noise(m, d, ids, seed)
    mujoco.mj_forward(m, d)
    penalty = TendonPenalty(m, LEG_TENDONS) if v.get("penalty") else None
    n_cycle, cluster = steps_per_cycle()
    trot = Trot(n_cycle, v.get("timing", "parametric"), spine_deg=v.get("spine_deg", 0.0))
    total = STAND_STEPS + (rl_steps + 1) * cluster
    rec = Recorder(m, total)
    qpos_log = np.zeros((total, m.nq)) if trace_qpos else None
    vel_adr = m.sensor_adr[m.sensor("com_vel").id]
    gyro_adr = m.sensor_adr[m.sensor("imu_gyro").id]
    hold = dict(STAND_CMD)

    def step(phase):
        if penalty is not None:
            mujoco.mj_fwdPosition(m, d)
            penalty.apply(m, d)
        mujoco.mj_step(m, d)
        sens = {"vel": d.sensordata[vel_adr:vel_adr + 3], "gyro": d.sensordata[gyro_adr:gyro_adr + 3]}
        if qpos_log is not None:
            qpos_log[rec.n] = d.qpos
        rec.push(m, d, ids, phase, sens)

    set_ctrl(d, ids, STAND_CMD, (0.0, 0.0), hold)
    for _ in range(STAND_STEPS):
        step(-1)
    gait_start = rec.n  # index of the first gait sample
    fell = False
    states = []
    for k in range(rl_steps + 1):  # cluster 0 is the one inside their reset
        for _ in range(cluster):
            legs, ts = trot.targets([a] * 4)
            set_ctrl(d, ids, legs, ts, hold)
            step(k)
        vm = rec.imu_vel[rec.n - cluster:rec.n].mean(axis=0)
        gm = rec.imu_gyro[rec.n - cluster:rec.n].mean(axis=0)
        states.append(np.concatenate([[2 * a - 1] * 4, [k % N_DIV], [-4.0 * vm[1]], vm, gm]))
        if rec.imu_pos[rec.n - 1, 2] < FALL_Z:
            fell = True
            break
    arr = rec.arrays()
    if qpos_log is not None:
        arr["qpos"] = qpos_log[: rec.n]
    info = dict(gait_start=gait_start, cluster=cluster, n_cycle=n_cycle, fell=fell,
                unreachable=trot.unreachable, states=np.array(states),
                meff=(np.array(penalty.meff_log) if penalty else None))
    return arr, info


# --------------------------------------------------------------------------------------------
# Figures.

def to_rep(v):
    """Vectors in their world frame (..., 3) -> REP 103."""
    return v @ P_REP.T


def quat_to_rpy_rep(q):
    """Trunk orientation (their world, their body axes) -> roll, pitch, yaw of the REP body axes."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - z * w)
    r[:, 0, 2] = 2 * (x * z + y * w)
    r[:, 1, 0] = 2 * (x * y + z * w)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - x * w)
    r[:, 2, 0] = 2 * (x * z - y * w)
    r[:, 2, 1] = 2 * (y * z + x * w)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    rr = P_REP @ r @ P_REP.T
    roll = np.arctan2(rr[:, 2, 1], rr[:, 2, 2])
    pitch = np.arcsin(np.clip(-rr[:, 2, 0], -1, 1))
    yaw = np.arctan2(rr[:, 1, 0], rr[:, 0, 0])
    return roll, pitch, yaw


def pct(x, ps=(5, 50, 95)):
    x = np.asarray(x)
    if x.size == 0:
        return None
    return {f"p{p}": float(np.percentile(x, p)) for p in ps}


def r6(x):
    if isinstance(x, dict):
        return {k: r6(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [r6(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(f"{float(x):.6g}")
    if isinstance(x, np.integer):
        return int(x)
    return x


def finish_lines(terrain_dir):
    out = {}
    for t in SCENES:
        p = os.path.join(terrain_dir, f"{t}.toml")
        if os.path.exists(p):
            out[t] = tomllib.load(open(p, "rb"))["finish_line_x_m"]
    return out


def episode_figures(arr, info, finish_x, detail):
    """Outcome (all terrains) and, with `detail`, the posture and clearance figures (flat)."""
    g0, cl, nc = info["gait_start"], info["cluster"], info["n_cycle"]
    pos = to_rep(arr["imu_pos"])
    x0 = pos[g0 - 1, 0]  # IMU at the end of the stand (gait start)
    xg = pos[g0 - 1:, 0]
    dist = float(xg[-1] - x0)
    gait_s = (len(arr["t"]) - g0) * DT
    out = {
        "distance_m": dist,
        "max_distance_m": float(xg.max() - x0),
        "gait_s": gait_s,
        "speed_mps": dist / gait_s if gait_s > 0 else 0.0,
        # the distance over the 200 agent RL steps only (after the cluster inside reset):
        "distance_rl_m": float(xg[-1] - pos[g0 - 1 + cl, 0]) if len(xg) > cl else 0.0,
        "start_x_world_m": float(x0),
        "max_x_world_m": float(pos[g0:, 0].max()),
        "fell": bool(info["fell"]),
        "clipped_steps": int(arr["clip"][g0:].sum()),
    }
    if finish_x is not None:
        out["passed"] = bool(out["max_x_world_m"] >= finish_x)
        out["passed_from_start"] = bool(out["max_distance_m"] >= finish_x)
    else:
        out["passed"] = out["passed_from_start"] = False
    out["status"] = "fallen" if out["fell"] else ("passed" if out["passed"] else "stuck")
    # Standing (last 100 stand steps) and trotting (from the second gait cycle on).
    stand = slice(g0 - 100, g0)
    trot = slice(g0 + nc, len(arr["t"]))
    out["imu_height_stand_m"] = float(pos[stand, 2].mean())
    if not detail:
        return out, None
    pooled = {}
    z = pos[trot, 2]
    pooled["imu_z"] = z
    roll, pitch, _ = quat_to_rpy_rep(arr["imu_quat"][trot])
    pooled["roll"], pooled["pitch"] = roll, pitch
    feet = to_rep(arr["foot"][trot])
    hips = to_rep(arr["hip"][trot])
    touch = arr["ground_force"][trot][:, :4] > 0.0
    sensor = arr["touch"][trot] > 0.0
    gf = arr["ground_force"][trot]
    pooled["load_tail"] = gf[:, 4]
    pooled["load_rest"] = gf[:, 5]
    pooled["load_total"] = gf.sum(axis=1)
    k = (np.arange(g0 + nc, len(arr["t"])) - g0) % nc  # controller step of each sample
    offsets = [0, nc // 2, nc // 2, 0]
    ten = arr["ten"][trot][:, :4]
    tmax = np.array([0.062, 0.062, 0.06, 0.06])
    for i, leg in enumerate(LEGS):
        pooled[f"foot_z_{leg}"] = feet[:, i, 2]
        # foot relative to the hip, in the leg base frame, forward component (REP x = -their y)
        rel = arr["foot"][trot][:, i] - arr["hip"][trot][:, i]
        xm = arr["base_xmat"][trot][:, i].reshape(-1, 3, 3)
        local = np.einsum("nji,nj->ni", xm, rel)
        pooled[f"foot_fwd_{leg}"] = -local[:, 1]
        pooled[f"foot_up_{leg}"] = local[:, 2]
        pooled[f"hip_z_{leg}"] = hips[:, i, 2]
        pooled[f"air_{leg}"] = ~touch[:, i]
        pooled[f"sensor_air_{leg}"] = ~sensor[:, i]
        # commanded swing: the curve's upper half, t in [0, pi) (their target one step earlier)
        pooled[f"swing_{leg}"] = ((k - 1 + offsets[i]) % nc) < nc // 2
        pooled[f"ten_{leg}"] = ten[:, i] - tmax[i]
    return out, pooled


def pooled_figures(pooled_list):
    """Figures over the pooled samples of all starts (flat)."""
    cat = {k: np.concatenate([p[k] for p in pooled_list]) for k in pooled_list[0]}
    f = {}
    f["imu_height_trot_m"] = dict(mean=float(cat["imu_z"].mean()), **pct(cat["imu_z"], (5, 95)))
    f["pitch_rad"] = pct(cat["pitch"], (5, 95))
    f["roll_rad"] = pct(cat["roll"], (5, 95))
    tot = cat["load_total"].mean()
    f["tail_load_fraction"] = float(cat["load_tail"].mean() / tot)
    f["other_body_load_fraction"] = float(cat["load_rest"].mean() / tot)
    f["tail_ground_contact_fraction"] = float((cat["load_tail"] > 0).mean())
    for pair, legs in (("front", ("fl", "fr")), ("hind", ("rl", "rr"))):
        fz = np.concatenate([cat[f"foot_z_{l}"] for l in legs])
        f[f"{pair}_foot_height_m"] = pct(fz)
        for axis, key in (("fwd", "x"), ("up", "z")):
            travel = []
            for p in pooled_list:
                for l in legs:
                    x = p[f"foot_{axis}_{l}"]
                    travel.append(np.percentile(x, 95) - np.percentile(x, 5))
            f[f"{pair}_foot_travel_{key}_p5_p95_m"] = float(np.mean(travel))
        hz = np.concatenate([cat[f"hip_z_{l}"] for l in legs])
        air = np.concatenate([cat[f"air_{l}"] for l in legs])
        swing = np.concatenate([cat[f"swing_{l}"] for l in legs])
        f[f"{pair}_hip_height_m"] = pct(hz, (5, 95))
        f[f"{pair}_hip_height_air_minus_contact_m"] = (
            float(hz[air].mean() - hz[~air].mean()) if air.any() and (~air).any() else None)
        f[f"{pair}_hip_height_swing_minus_stance_m"] = float(hz[swing].mean() - hz[~swing].mean())
        f[f"{pair}_duty_factor"] = float(1.0 - air.mean())
        f[f"{pair}_duty_factor_touch_sensor"] = float(
            1.0 - np.concatenate([cat[f"sensor_air_{l}"] for l in legs]).mean())
        ex = np.concatenate([cat[f"ten_{l}"] for l in legs])
        at = ex >= 0.0
        f[f"{pair}_tendon_at_limit_fraction"] = float(at.mean())
        f[f"{pair}_tendon_slack_fraction"] = float(1.0 - at.mean())
        f[f"{pair}_tendon_past_limit_m"] = pct(ex[at]) if at.any() else None
    return f


def summarize(eps):
    d = np.array([e["distance_m"] for e in eps])
    st = [e["status"] for e in eps]
    return {
        "starts": len(eps),
        "passed": st.count("passed"),
        "stuck": st.count("stuck"),
        "fallen": st.count("fallen"),
        "distance_m": dict(mean=float(d.mean()), min=float(d.min()), max=float(d.max()),
                           std=float(d.std())),
        "speed_mps_mean": float(np.mean([e["speed_mps"] for e in eps])),
        "imu_height_stand_m_mean": float(np.mean([e["imu_height_stand_m"] for e in eps])),
    }


# --------------------------------------------------------------------------------------------
# --describe: the model's facts as numbers (REP 103, SI), for docs/authors-model.md.

def _size_rep(m, g):
    """Geom size in the REP-converted local frame (a box's x and y half-extents swap)."""
    sz = [float(v) for v in m.geom_size[g]]
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
        sz = [sz[1], sz[0], sz[2]]
    return sz


def _q_rep(q):
    """Rotation quaternion (w, x, y, z) in their axes -> the same rotation in REP axes."""
    return [float(q[0])] + [float(v) for v in P_REP @ np.asarray(q[1:])]


def describe(models_dir):
    m = build(models_dir, "flat", "published")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    imu = d.site_xpos[m.site("imu").id].copy()
    name = lambda t, i: mujoco.mj_id2name(m, t, i) or f"<{i}>"
    B, J, G, S = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_SITE
    gtype = {0: "plane", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box", 7: "mesh"}
    bodies = []
    for b in range(1, m.nbody):
        if name(B, b) == "straight_line":
            continue
        geoms = []
        for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b]):
            geoms.append(dict(
                name=name(G, g), type=gtype.get(int(m.geom_type[g]), int(m.geom_type[g])),
                size=_size_rep(m, g), pos=[float(v) for v in P_REP @ m.geom_pos[g]],
                quat=_q_rep(m.geom_quat[g]), contype=int(m.geom_contype[g]),
                conaffinity=int(m.geom_conaffinity[g]), friction=[float(v) for v in m.geom_friction[g]]))
        joints = []
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                joints.append(dict(name=name(J, j), type="free"))
                continue
            dof = m.jnt_dofadr[j]
            joints.append(dict(
                name=name(J, j), type="hinge", axis=[float(v) for v in P_REP @ m.jnt_axis[j]],
                pos=[float(v) for v in P_REP @ m.jnt_pos[j]],
                range_rad=[float(v) for v in m.jnt_range[j]], limited=bool(m.jnt_limited[j]),
                ref_rad=float(m.qpos0[m.jnt_qposadr[j]]), springref_rad=float(m.qpos_spring[m.jnt_qposadr[j]]),
                stiffness=float(m.jnt_stiffness[j]), damping=float(m.dof_damping[dof]),
                armature=float(m.dof_armature[dof]), solreflimit=[float(v) for v in m.jnt_solref[j]],
                solimplimit=[float(v) for v in m.jnt_solimp[j]]))
        sites = [dict(name=name(S, s), pos=[float(v) for v in P_REP @ m.site_pos[s]])
                 for s in range(m.nsite) if m.site_bodyid[s] == b and not re.match(r"s(t_)?\d+(_ss)?$", name(S, s))]
        bodies.append(dict(
            name=name(B, b), parent=name(B, m.body_parentid[b]) if m.body_parentid[b] else "world",
            pos=[float(v) for v in P_REP @ m.body_pos[b]], quat=_q_rep(m.body_quat[b]),
            pos_from_imu_ref_pose=[float(v) for v in P_REP @ (d.xpos[b] - imu)],
            mass=float(m.body_mass[b]), com=[float(v) for v in P_REP @ m.body_ipos[b]],
            inertia_principal=[float(v) for v in m.body_inertia[b]], inertia_quat=_q_rep(m.body_iquat[b]),
            subtree_mass=float(m.body_subtreemass[b]), geoms=geoms, joints=joints, sites=sites))
    tendons = []
    for t in range(m.ntendon):
        path = []
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            typ = int(m.wrap_type[w])
            if typ == mujoco.mjtWrap.mjWRAP_SITE:
                path.append(dict(site=name(S, m.wrap_objid[w])))
            elif typ in (mujoco.mjtWrap.mjWRAP_CYLINDER, mujoco.mjtWrap.mjWRAP_SPHERE):
                ss = int(m.wrap_prm[w])
                path.append(dict(geom=name(G, m.wrap_objid[w]), sidesite=name(S, ss) if ss >= 0 else None))
        tendons.append(dict(name=name(mujoco.mjtObj.mjOBJ_TENDON, t),
                            range=[float(v) for v in m.tendon_range[t]], limited=bool(m.tendon_limited[t]),
                            solreflimit=[float(v) for v in m.tendon_solref_lim[t]],
                            solimplimit=[float(v) for v in m.tendon_solimp_lim[t]],
                            length_ref_pose=float(d.ten_length[t]), path=path))
    acts = []
    for a in range(m.nu):
        acts.append(dict(name=name(mujoco.mjtObj.mjOBJ_ACTUATOR, a),
                         joint=name(J, m.actuator_trnid[a, 0]), kp=float(m.actuator_gainprm[a, 0]),
                         kv=float(-m.actuator_biasprm[a, 2]), gear=float(m.actuator_gear[a, 0]),
                         ctrlrange=[float(v) for v in m.actuator_ctrlrange[a]],
                         forcerange=[float(v) for v in m.actuator_forcerange[a]]))
    opt = m.opt
    options = dict(timestep=opt.timestep, integrator=int(opt.integrator), cone=int(opt.cone),
                   solver=int(opt.solver), iterations=int(opt.iterations), tolerance=opt.tolerance,
                   noslip_iterations=int(opt.noslip_iterations), noslip_tolerance=opt.noslip_tolerance,
                   impratio=opt.impratio, override=bool(opt.enableflags & 1),
                   o_solref=list(map(float, opt.o_solref)), o_solimp=list(map(float, opt.o_solimp)),
                   o_margin=float(opt.o_margin), o_friction=list(map(float, opt.o_friction)),
                   gravity=list(map(float, opt.gravity)))
    mech = leg_mechanism(m)
    ikc = ik_check(m, mech)
    lumps = lumped_inertias(m, d)
    return r6(dict(mujoco=mujoco.__version__, imu_ref_pose_world=[float(v) for v in P_REP @ imu],
                   total_mass=float(m.body_subtreemass[m.body("mouse").id]), options=options,
                   bodies=bodies, tendons=tendons, actuators=acts, leg_mechanism=mech, ik_check=ikc,
                   lumped=lumps,
                   steps_per_cycle=steps_per_cycle()[0], cluster=steps_per_cycle()[1]))


def lumped_inertias(m, d):
    """Composite rigid bodies in the reference pose, in the trunk frame (REP axes), positions from
    the IMU site: the trunk (everything but the moving leg links and reels) and each leg link."""
    trunk_id = m.body("mouse").id
    rt = d.xmat[trunk_id].reshape(3, 3)
    imu = d.site_xpos[m.site("imu").id]
    moving = set()
    for leg in LEGS:
        for root in (f"main_leg_{leg}", f"servo2_{leg}"):
            rid = m.body(root).id
            for b in range(m.nbody):
                a = b
                while a > 0 and a != rid:
                    a = m.body_parentid[a]
                if a == rid:
                    moving.add(b)
    robot = [b for b in range(1, m.nbody) if m.body_rootid[b] == trunk_id]

    def composite(bs):
        mass = sum(m.body_mass[b] for b in bs)
        com = sum(m.body_mass[b] * d.xipos[b] for b in bs) / mass
        inertia = np.zeros((3, 3))
        for b in bs:
            r = d.ximat[b].reshape(3, 3)
            ib = r @ np.diag(m.body_inertia[b]) @ r.T
            x = d.xipos[b] - com
            inertia += ib + m.body_mass[b] * (x @ x * np.eye(3) - np.outer(x, x))
        ir = P_REP @ rt.T @ inertia @ rt @ P_REP.T
        return dict(mass=float(mass), com_from_imu=[float(v) for v in P_REP @ rt.T @ (com - imu)],
                    inertia_about_com=[[float(v) for v in row] for row in ir])

    out = {"robot": composite(robot), "trunk": composite([b for b in robot if b not in moving])}
    # The trunk's parts as a compound body: every massive body and every colliding geom, in the
    # trunk frame (REP axes) from the IMU site, reference pose.
    gtype = {2: "sphere", 3: "capsule", 5: "cylinder", 6: "box"}
    parts, geoms = [], []
    for b in robot:
        if b in moving:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"<{b}>"
        if m.body_mass[b] > 0:
            r = rt.T @ d.ximat[b].reshape(3, 3)
            ib = P_REP @ r @ np.diag(m.body_inertia[b]) @ r.T @ P_REP.T
            parts.append(dict(body=name, mass=float(m.body_mass[b]),
                              com_from_imu=[float(v) for v in P_REP @ rt.T @ (d.xipos[b] - imu)],
                              inertia_about_com=[[float(v) for v in row] for row in ib]))
        for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b]):
            if not (m.geom_contype[g] or m.geom_conaffinity[g]):
                continue
            r = P_REP @ rt.T @ d.geom_xmat[g].reshape(3, 3) @ P_REP.T
            q = np.zeros(4)
            mujoco.mju_mat2Quat(q, r.flatten())
            geoms.append(dict(geom=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g), body=name,
                              type=gtype.get(int(m.geom_type[g]), int(m.geom_type[g])),
                              size=_size_rep(m, g),
                              pos_from_imu=[float(v) for v in P_REP @ rt.T @ (d.geom_xpos[g] - imu)],
                              quat=[float(v) for v in q],
                              note="size: radius, half-length (capsule, cylinder along local z) or "
                                   "half-extents along local x, y, z (box), local axes = quat"))
    out["trunk_parts"] = parts
    out["trunk_collision_geoms"] = geoms
    for leg in LEGS:
        for part in ("main_leg", "lower_leg", "foot", "servo2"):
            bid = m.body(f"{part}_{leg}").id
            out[f"{part}_{leg}"] = composite([b for b in range(1, m.nbody) if b == bid or
                                              m.body_parentid[b] == bid and m.body_mass[b] == 0])
    return out


def taut_knee(kind, mech_leg, m2_joint):
    """Knee joint angle at which the tendon is at its length limit, for a reel joint angle."""
    l1, l2, ref = mech_leg["thigh_l1_m"], mech_leg["pickup_l2_m"], mech_leg["knee_ref_rad"]
    dd = mech_leg["length_limit_m"] - (mech_leg["reel_length_at_m2_0_m"]
                                       + mech_leg["reel_dL_dm2_m_per_rad"] * m2_joint)
    c = (dd * dd - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if kind == "F":
        return ref - math.acos(max(-1.0, min(1.0, c)))
    return ref - math.asin(max(-1.0, min(1.0, c)))


def ik_check(m, mech):
    """Where the model puts the foot for their IK's commands along the a = 1 curve.

    Per phase: (m1, m2) from their IK for the tilted target; the model's knee where the tendon is
    taut (closed form), the ankle at its spring rest (qpos 0), no load. Returns the largest
    distance between the target and the model's foot site, in the leg base frame.
    """
    d = mujoco.MjData(m)
    out = {}
    n_cycle = steps_per_cycle()[0]
    for leg, kind in (("fl", "F"), ("rl", "H")):
        ik = LegIK(kind)
        errs, knees = [], []
        for k in range(0, n_cycle, 4):
            t = 2 * math.pi * k / n_cycle
            u, w = curve_point(kind, t, 1.0)
            tilt = CURVE[kind][4]
            ut, wt = math.cos(tilt) * u - math.sin(tilt) * w, math.cos(tilt) * w + math.sin(tilt) * u
            q1, q2 = ik(ut, wt)
            mujoco.mj_resetData(m, d)
            d.qpos[m.jnt_qposadr[m.joint(f"m1_{leg}").id]] = q1
            d.qpos[m.jnt_qposadr[m.joint(f"m2_{leg}").id]] = q2
            qk = taut_knee(kind, mech[leg], q2)
            knees.append(qk)
            d.qpos[m.jnt_qposadr[m.joint(f"knee1_{leg}").id]] = qk
            d.qpos[m.jnt_qposadr[m.joint(f"ankle_{leg}").id]] = 0.0
            mujoco.mj_kinematics(m, d)
            base = m.body_parentid[m.body(f"main_leg_{leg}").id]
            rel = d.site_xpos[m.site(f"foot_s_{leg}").id] - d.xpos[m.body(f"main_leg_{leg}").id]
            loc = d.xmat[base].reshape(3, 3).T @ rel
            errs.append(math.hypot(loc[1] - ut, loc[2] - wt))  # their u = +y of the base frame
        out[kind] = dict(max_error_m=max(errs), mean_error_m=float(np.mean(errs)),
                         knee_range_rad=[min(knees), max(knees)])
    return out


def leg_mechanism(m):
    """Tendon length as a function of the reel (m2) and knee angles, checked against MuJoCo.

    L = L_reel(m2) + d(knee): the router site sits on the m1 axis, so the hip-to-pickup distance d
    depends on the knee only and the reel part on m2 only. Fitted: L_reel(m2) = L0 + s r m2.
    """
    d = mujoco.MjData(m)
    out = {}
    for leg in LEGS:
        kind = "F" if leg in ("fl", "fr") else "H"
        jk, j2, j1 = m.joint(f"knee1_{leg}"), m.joint(f"m2_{leg}"), m.joint(f"m1_{leg}")
        t = m.tendon(f"m2_tendon_{leg}").id
        rng = m.jnt_range[jk.id]
        rows = []
        for m2 in np.linspace(-1.5, 1.5, 7):
            for qk in np.linspace(rng[0], rng[1], 9):
                for m1 in (-0.5, 0.0, 0.5):
                    mujoco.mj_resetData(m, d)
                    d.qpos[m.jnt_qposadr[jk.id]] = qk
                    d.qpos[m.jnt_qposadr[j2.id]] = m2
                    d.qpos[m.jnt_qposadr[j1.id]] = m1
                    mujoco.mj_fwdPosition(m, d)
                    router = d.site_xpos[m.site(f"router_{'shoulder' if kind == 'F' else 'hip'}_{leg}").id]
                    pick = d.site_xpos[m.site(f"m2_pickup_{leg}").id]
                    jac = tendon_jacobian(m, d, t)
                    rows.append((m2, qk, m1, d.ten_length[t], float(np.linalg.norm(pick - router)),
                                 jac[m.jnt_dofadr[j2.id]], jac[m.jnt_dofadr[jk.id]], jac[m.jnt_dofadr[j1.id]],
                                 float(np.abs(np.delete(jac, [m.jnt_dofadr[j2.id], m.jnt_dofadr[jk.id]])).max())))
        a = np.array(rows)
        reel = a[:, 3] - a[:, 4]
        coef = np.polyfit(a[:, 0], reel, 1)
        # d(knee) in closed form: d^2 = l1^2 + l2^2 + 2 l1 l2 cos(q - ref) (front, straight at ref)
        # or l1^2 + l2^2 - 2 l1 l2 sin(q - ref) (hind, shank at right angles at ref).
        ref = m.qpos0[m.jnt_qposadr[jk.id]]
        l1 = abs(m.body_pos[m.body(f"lower_leg_{leg}").id][2])
        pk = m.site_pos[m.site(f"m2_pickup_{leg}").id]
        l2 = float(np.linalg.norm(pk))
        if kind == "F":
            dk = np.sqrt(l1 ** 2 + l2 ** 2 + 2 * l1 * l2 * np.cos(a[:, 1] - ref))
        else:
            dk = np.sqrt(l1 ** 2 + l2 ** 2 - 2 * l1 * l2 * np.sin(a[:, 1] - ref))
        lmax = float(m.tendon_range[t, 1])
        out[leg] = dict(
            reel_length_at_m2_0_m=float(coef[1]), reel_dL_dm2_m_per_rad=float(coef[0]),
            reel_fit_residual_max_m=float(np.abs(reel - np.polyval(coef, a[:, 0])).max()),
            dL_dm2_range=[float(a[:, 5].min()), float(a[:, 5].max())],
            dL_dknee_range=[float(a[:, 6].min()), float(a[:, 6].max())],
            dL_dm1_max_abs=float(np.abs(a[:, 7]).max()),
            dL_other_dofs_max_abs=float(a[:, 8].max()),
            thigh_l1_m=float(l1), pickup_l2_m=l2, knee_ref_rad=float(ref),
            closed_form_d_residual_max_m=float(np.abs(dk - a[:, 4]).max()),
            length_limit_m=lmax,
            taut_hip_pickup_at_m2_0_m=lmax - float(coef[1]),
            ik_lr0_m=LEGPAR[kind]["lr0"], ik_l2_m=LEGPAR[kind]["l2"], ik_l1_m=LEGPAR[kind]["l1"])
    return out


# --------------------------------------------------------------------------------------------

def qpos_names(m):
    names = []
    for j in range(m.njnt):
        n = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            names += [f"{n}_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
        else:
            names.append(n)
    return names


def command_line(argv):
    """The harness command with the checkout path and output paths replaced by placeholders."""
    out, skip = ["scripts/authors_reference.py"], None
    for a in argv:
        if skip:
            out.append(skip)
            skip = None
            continue
        key = a.split("=", 1)[0]
        if key in ("--authors", "--json", "--trace-dir"):
            placeholder = {"--authors": "<checkout>", "--json": "<out.json>", "--trace-dir": "<dir>"}[key]
            if "=" in a:
                out.append(f"{key}={placeholder}")
            else:
                out.append(a)
                skip = placeholder
            continue
        out.append(a)
    return " ".join(out)


def inside_repo(path):
    repo = os.path.realpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    p = os.path.realpath(path)
    return p == repo or p.startswith(repo + os.sep)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--authors", help="checkout of RicardoZon/Rat_RL_SB3")
    ap.add_argument("--terrains", default="flat,planks,uphill,logs,stairs")
    ap.add_argument("--starts", type=int, default=10, help="noisy starts, seeds first..first+N-1")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--variant", action="append", help="repeatable; default: published")
    ap.add_argument("--action", type=float, default=1.0, help="open-loop action a in [0, 1]")
    ap.add_argument("--rl-steps", type=int, default=200)
    ap.add_argument("--terrain-dir", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                         "..", "models", "terrains"))
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--trace-dir", help="write one NPZ per episode here (outside the project)")
    ap.add_argument("--describe", help="write the model facts (JSON) here and exit")
    ap.add_argument("--list-variants", action="store_true")
    ap.add_argument("--combine", nargs="+", metavar="RUN.json",
                    help="merge the --json outputs of several runs into the file given by --json")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()
    if args.list_variants:
        for k, v in VARIANTS.items():
            print(f"{k:22s} {v['doc']}")
        return
    if args.combine:
        if not args.json:
            ap.error("--combine needs --json OUT")
        runs = [json.load(open(p)) for p in args.combine]
        versions = sorted({r["mujoco"] for r in runs})
        out = {"about": "Open-loop trot (a = 1) on the authors' published MuJoCo model, measured by "
                        "scripts/authors_reference.py; see models/reference/README.md.",
               "mujoco": versions[0] if len(versions) == 1 else versions,
               "runs": runs}
        open(args.json, "w").write(json.dumps(out, indent=1) + "\n")
        return
    if not args.authors:
        ap.error("--authors is required")
    tmp, models, missing = prepare_models(args.authors)
    try:
        if args.describe:
            facts = describe(models)
            facts["placeholder_meshes"] = missing
            facts["authors_commit"] = authors_commit(args.authors)
            facts["command"] = command_line(sys.argv[1:])
            json.dump(facts, open(args.describe, "w"), indent=1)
            print(f"wrote {args.describe}")
            return
        if args.trace_dir:
            if inside_repo(args.trace_dir):
                sys.exit("--trace-dir must lie outside the project")
            os.makedirs(args.trace_dir, exist_ok=True)
        terrains = [t.strip() for t in args.terrains.split(",") if t.strip()]
        variants = args.variant or ["published"]
        for v in variants:
            if v not in VARIANTS:
                sys.exit(f"unknown variant {v} (see --list-variants)")
        finish = finish_lines(args.terrain_dir)
        seeds = list(range(args.first_seed, args.first_seed + args.starts))
        result = {
            "mujoco": mujoco.__version__, "numpy": np.__version__,
            "command": command_line(sys.argv[1:]),
            "authors_commit": authors_commit(args.authors),
            "placeholder_meshes": missing,
            "protocol": dict(dt_s=DT, stand_steps=STAND_STEPS, cluster_steps=steps_per_cycle()[1],
                             steps_per_cycle=steps_per_cycle()[0], rl_steps=args.rl_steps,
                             reset_clusters=1, action=args.action, fall_height_m=FALL_Z,
                             seeds=seeds, noise=dict(xy_m=NOISE_XY_M, yaw_rad=NOISE_YAW_RAD,
                                                     hinge_rad=NOISE_HINGE_RAD),
                             finish_lines_x_m=finish,
                             finish_frame="their world: origin 0.045 m ahead of the IMU site in "
                                          "the reference pose (the obstacles' positions coincide "
                                          "with our terrain files')"),
            "variants": {},
        }
        for v in variants:
            vres = {"doc": VARIANTS[v]["doc"], "terrains": {}}
            for t in terrains:
                m = build(models, t, v)
                t0 = time.time()
                eps, pooled = [], []
                for s in seeds:
                    arr, info = run_episode(m, s, args.action, args.rl_steps, v,
                                            trace_qpos=bool(args.trace_dir))
                    fig, pool = episode_figures(arr, info, finish.get(t), detail=(t == "flat"))
                    fig["seed"] = s
                    if info["meff"] is not None and len(info["meff"]):
                        fig["tendon_meff_kg"] = pct(info["meff"])
                    eps.append(fig)
                    if pool is not None:
                        pooled.append(pool)
                    if args.trace_dir:
                        np.savez_compressed(os.path.join(args.trace_dir, f"{v}_{t}_s{s}.npz"),
                                            states=info["states"], gait_start=info["gait_start"],
                                            qpos_names=np.array(qpos_names(m)),
                                            tendon_names=np.array([mujoco.mj_id2name(
                                                m, mujoco.mjtObj.mjOBJ_TENDON, i) for i in range(m.ntendon)]),
                                            actuator_names=np.array([mujoco.mj_id2name(
                                                m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]),
                                            **arr)
                    if not args.quiet:
                        print(f"{v:18s} {t:7s} seed {s:2d}: {fig['status']:6s} "
                              f"{fig['distance_m']:.3f} m  ({time.time() - t0:.0f} s)", flush=True)
                summ = summarize(eps)
                if pooled:
                    summ["flat_figures"] = pooled_figures(pooled)
                vres["terrains"][t] = dict(summary=summ, episodes=eps)
            result["variants"][v] = vres
        result = r6(result)
        text = json.dumps(result, indent=1)
        if args.json:
            open(args.json, "w").write(text + "\n")
        if not args.quiet or not args.json:
            for v, vr in result["variants"].items():
                for t, tr in vr["terrains"].items():
                    s = tr["summary"]
                    print(f"{v:18s} {t:7s} passed {s['passed']:2d} stuck {s['stuck']:2d} "
                          f"fallen {s['fallen']:2d}  distance {s['distance_m']['mean']:.3f} m "
                          f"[{s['distance_m']['min']:.3f}, {s['distance_m']['max']:.3f}] "
                          f"{s['speed_mps_mean']:.3f} m/s")
                    if "flat_figures" in s:
                        print(json.dumps(s["flat_figures"]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
