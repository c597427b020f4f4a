"""The env written the authors' way: a ``gymnasium.Env`` in Python that does the hierarchical
mapping (eq. 2-7) and the leg IK (eq. 8) in Python on every physics step and steps MuJoCo through
its Python bindings, on this project's generated MJCF (``models/generated/mujoco/<terrain>.xml``,
the rigid twin) with the shipped specs (``models/robot/rat.toml``, ``models/env.toml``).

Method (docs/authors-model.md; rat-core's ``mapping`` and ``kinematics`` modules): one RL step is
one time cluster of ``n_step`` physics steps (``int(1 / (dt f) / 2)`` rounded up to a multiple of
``n_div``: 47 steps of 2 ms); per physics step each leg's phase ``theta = 2 pi (k / N + phi)``
gives the foot target ``C + a B(theta) d(theta)`` on the tilted half-ellipse (eq. 7, polar
timing), the closed-form IK gives the motor signals ``(q1, q2)``, clipped to the command range
(eq. 1), and the tendon transmission gives the servo targets (hip, knee). The observation is eq.
12 (``a``, phase index, reward, cluster-mean IMU velocity and gyro), the reward eq. 13
(``K_vel`` times the mean forward world velocity), the episode ends when the IMU is below the fall
height or after ``max_rl_steps`` clusters. Actions in ``[-1, 1]`` mapped by ``(x + 1) / 2``, as the
authors' agents act. Only the speed of this env is compared (``sb3_compare.py``); it is not a
bit-for-bit copy of the Rust env (no settle-window IMU filter, no start noise).
"""

from __future__ import annotations

import math
import os
import tomllib

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
LEGS = ("LF", "RF", "LH", "RH")


def _angle_opposite(a: float, b: float, c: float) -> float:
    """The angle opposite side ``c`` in the triangle ``(a, b, c)``."""
    return math.acos(max(-1.0, min(1.0, (a * a + b * b - c * c) / (2.0 * a * b))))


class Leg:
    """One leg's curve and closed-form IK, in the leg plane (x forward, z up, from the hip)."""

    def __init__(self, links: dict, curve: dict, hind: bool, phi: float, n: int, scale: float):
        self.sign = -1.0 if hind else 1.0
        self.l1, self.l2 = links["l1_m"], links["l2_m"]
        self.lr0, self.rp = links["lr0_m"], links["rp_m"]
        l3, l4 = links["l3_m"], links["l4_m"]
        alpha = math.radians(links["alpha_deg"])
        self.la = math.sqrt(l3 * l3 + l4 * l4 - 2.0 * l3 * l4 * math.cos(math.pi - alpha))
        self.beta = _angle_opposite(l3, self.la, l4)
        self.cx, self.cz = curve["centre_m"]
        self.a, self.up, self.down = curve["half_length_m"], curve["swing_height_m"], curve["stance_depth_m"]
        t = math.radians(curve["tilt_deg"])
        self.ct, self.st = math.cos(t), math.sin(t)
        self.phi, self.n, self.scale = phi, n, scale

    def target(self, k: int, ratio: float) -> tuple[float, float]:
        """Eq. 4-7: the foot target at gait step ``k`` for ratio ``a`` (m)."""
        f = (k % self.n) / self.n + self.phi
        th = 2.0 * math.pi * (f - math.floor(f))
        s, c = math.sin(th), math.cos(th)
        b = self.up if s >= 0.0 else self.down
        radius = self.a * b / math.sqrt((b * c) ** 2 + (self.a * s) ** 2)
        x, z = -c, s
        dx, dz = x * self.ct + z * self.st, -x * self.st + z * self.ct
        rho = self.scale * ratio * radius
        return self.cx + rho * dx, self.cz + rho * dz

    def ik(self, x: float, z: float) -> tuple[float, float]:
        """Eq. 8: motor signals ``(q1, q2)`` of the foot target (rad)."""
        d2 = x * x + z * z
        lo, hi = abs(self.l1 - self.la), self.l1 + self.la
        d = min(max(math.sqrt(d2), lo), hi)
        four_area = math.sqrt(max((hi - d) * (hi + d) * (d - lo) * (d + lo), 0.0))
        kc = self.l1 ** 2 + self.la ** 2 - d2
        gamma_a = math.atan2(four_area, kc)
        hc = self.l1 ** 2 + d2 - self.la ** 2
        hs = self.sign * four_area
        psi = math.atan2(x * hc + z * hs, -z * hc + x * hs)
        g3 = gamma_a + self.sign * self.beta
        ob = math.sqrt(max(self.l1 ** 2 + self.l2 ** 2 - 2.0 * self.l1 * self.l2 * math.cos(g3), 0.0))
        return self.sign * psi, self.sign * (ob - self.lr0) / self.rp

    def joints(self, q1: float, q2: float) -> tuple[float, float]:
        """The tendon transmission: servo targets (hip, knee) of the motor signals (rad)."""
        psi = self.sign * q1
        ob = min(max(self.lr0 + self.sign * q2 * self.rp, abs(self.l1 - self.l2)), self.l1 + self.l2)
        gamma_a = min(max(_angle_opposite(self.l1, self.l2, ob) - self.sign * self.beta, 0.0), math.pi)
        return -psi, self.sign * (gamma_a - math.pi)


class AuthorsWayEnv(gymnasium.Env):
    """The rigid twin on MuJoCo (Python bindings), mapping and IK in Python every physics step."""

    metadata = {"render_modes": []}

    def __init__(self, terrain: str = "planks") -> None:
        with open(os.path.join(ROOT, "models/robot/rat.toml"), "rb") as f:
            robot = tomllib.load(f)
        with open(os.path.join(ROOT, "models/env.toml"), "rb") as f:
            env = tomllib.load(f)
        self.model = mujoco.MjModel.from_xml_path(os.path.join(ROOT, f"models/generated/mujoco/{terrain}.xml"))
        self.data = mujoco.MjData(self.model)
        self.dt = self.model.opt.timestep
        gait = env["gait"]
        n = int(1.0 / (self.dt * gait["timing"]["frequency_hz"]) / 2.0)
        self.n_step = n // gait["n_div"] + 1
        self.n_cycle = self.n_step * gait["n_div"]
        self.n_div = gait["n_div"]
        scale = env["curves"]["radius_scale"]
        self.legs = [
            Leg(robot["legs"]["hind" if i >= 2 else "front"]["links"],
                env["curves"]["hind" if i >= 2 else "front"], i >= 2,
                gait["phase_offsets"][i], self.n_cycle, scale)
            for i in range(4)
        ]
        self.lo, self.hi = robot["servo"]["command_range_rad"]
        ep = env["episode"]
        self.max_steps, self.settle, self.fall = ep["max_rl_steps"], ep["settle_steps"], ep["fall_height_m"]
        self.k_vel = env["reward"]["k_vel"]
        self.ctrl_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{l}_{j}")
                         for l in LEGS for j in ("hip", "knee")]
        sensor = lambda name: self.model.sensor_adr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)]
        self.s_pos, self.s_vel, self.s_gyro = sensor("imu_pos"), sensor("imu_linvel"), sensor("imu_gyro")
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (12,), np.float64)

    def _ctrl(self, k: int, a) -> None:
        ctrl = self.data.ctrl
        for i, leg in enumerate(self.legs):
            x, z = leg.target(k, a[i])
            q1, q2 = leg.ik(x, z)
            q1, q2 = min(max(q1, self.lo), self.hi), min(max(q2, self.lo), self.hi)
            hip, knee = leg.joints(q1, q2)
            ctrl[self.ctrl_ids[2 * i]] = hip
            ctrl[self.ctrl_ids[2 * i + 1]] = knee

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        # The stand: every foot at its motion centre (a = 0).
        self._ctrl(0, (0.0, 0.0, 0.0, 0.0))
        for _ in range(self.settle):
            mujoco.mj_step(self.model, self.data)
        self.k = 0
        self.rl_step = 0
        obs = np.zeros(12)
        sd = self.data.sensordata
        obs[6:9] = sd[self.s_vel:self.s_vel + 3]
        obs[9:12] = sd[self.s_gyro:self.s_gyro + 3]
        return obs, {}

    def step(self, action):
        a = [(float(x) + 1.0) * 0.5 for x in action]
        phase = self.rl_step % self.n_div
        vel = np.zeros(3)
        gyro = np.zeros(3)
        sd = self.data.sensordata
        for _ in range(self.n_step):
            self._ctrl(self.k, a)
            mujoco.mj_step(self.model, self.data)
            self.k += 1
            vel += sd[self.s_vel:self.s_vel + 3]
            gyro += sd[self.s_gyro:self.s_gyro + 3]
        vel /= self.n_step
        gyro /= self.n_step
        self.rl_step += 1
        reward = self.k_vel * vel[0]
        z = sd[self.s_pos + 2]
        terminated = bool(z < self.fall or not np.isfinite(z))
        if terminated:
            reward += -1.0
        truncated = not terminated and self.rl_step >= self.max_steps
        obs = np.concatenate([a, [phase, reward], vel, gyro])
        return obs, float(reward), terminated, truncated, {}
