//! The treadmill backend (see the [module docs](super)).

use rat_core::backend::{InitialState, PhysicsBackend, SensorFrame};
use rat_core::error::BackendError;
use rat_core::leg::{JointKind, Leg, NUM_JOINTS, joint_index};
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;

/// Segments of the tail chain of [`TreadmillParams::load`].
pub const TAIL_SEGMENTS: usize = 19;

/// Parameters of the [`Treadmill`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreadmillParams {
    /// Speed gained per rad/s of filtered backward hip sweep, per leg LF, RF, LH, RH (m/rad).
    pub gains: [f64; 4],
    /// Quadratic cost of the sweep, per leg (m s/rad^2).
    pub costs: [f64; 4],
    /// Servo speed limit (rad/s).
    pub servo_speed_rad_s: f64,
    /// Time constant of the sweep filter (s).
    pub sweep_filter_s: f64,
    /// Time constant of the body speed (s).
    pub velocity_time_constant_s: f64,
    /// Integration substeps of the tail chain per physics step (0: no tail).
    pub load: u32,
    /// Physics timestep (s); must equal the robot spec's.
    pub timestep_s: f64,
}

impl Default for TreadmillParams {
    fn default() -> Self {
        // With the shipped foot curves the filtered backward hip sweep is about 1.75 rad/s (fore)
        // and 1.5 rad/s (hind) per unit of ratio, so a*_l = gain / (2 cost k_l) would be 0.9 (fore)
        // and 0.35 (hind); the sweep's fluctuation within a cycle moves the measured optimum of an
        // episode to about (0.75, 0.75, 0.3, 0.3), with a return of 71.
        let (kf, kh, g) = (1.75, 1.5, 0.05);
        TreadmillParams {
            gains: [g; 4],
            costs: [
                g / (2.0 * kf * 0.9),
                g / (2.0 * kf * 0.9),
                g / (2.0 * kh * 0.35),
                g / (2.0 * kh * 0.35),
            ],
            servo_speed_rad_s: 8.0,
            sweep_filter_s: 0.3,
            velocity_time_constant_s: 0.1,
            load: 0,
            timestep_s: 0.002,
        }
    }
}

/// The treadmill's full state (its snapshot).
#[derive(Debug, Clone, PartialEq)]
pub struct TreadmillState {
    t: f64,
    x: f64,
    y: f64,
    z: f64,
    v: f64,
    q: [f64; NUM_JOINTS],
    qdot: [f64; NUM_JOINTS],
    target: [f64; NUM_JOINTS],
    sweep: [f64; 4],
    tail: [f64; 2 * TAIL_SEGMENTS],
    steps: u64,
}

/// A deterministic stand-in backend where walking speed depends on the hip motion (see the module
/// docs).
#[derive(Debug, Clone)]
pub struct Treadmill {
    params: TreadmillParams,
    s: TreadmillState,
}

impl Treadmill {
    /// A treadmill with `params`.
    pub fn new(params: TreadmillParams) -> Treadmill {
        Treadmill {
            params,
            s: TreadmillState {
                t: 0.0,
                x: 0.0,
                y: 0.0,
                z: 0.064,
                v: 0.0,
                q: [0.0; NUM_JOINTS],
                qdot: [0.0; NUM_JOINTS],
                target: [0.0; NUM_JOINTS],
                sweep: [0.0; 4],
                tail: [0.0; 2 * TAIL_SEGMENTS],
                steps: 0,
            },
        }
    }

    /// The factory signature trainers take: a default treadmill for any scene.
    ///
    /// # Errors
    /// Never; the signature matches real backends'.
    pub fn build(_scene: &CompiledScene) -> Result<Treadmill, BackendError> {
        Ok(Treadmill::new(TreadmillParams::default()))
    }

    /// Current forward speed (m/s).
    pub fn speed(&self) -> f64 {
        self.s.v
    }

    fn tail_step(&mut self, accel: f64) {
        let n = self.params.load;
        if n == 0 {
            return;
        }
        let h = self.params.timestep_s / f64::from(n);
        let (k, c) = (400.0, 0.8);
        for _ in 0..n {
            for i in 0..TAIL_SEGMENTS {
                let th = self.s.tail[2 * i];
                let left = if i == 0 {
                    0.0
                } else {
                    self.s.tail[2 * (i - 1)]
                };
                let right = if i + 1 == TAIL_SEGMENTS {
                    th
                } else {
                    self.s.tail[2 * (i + 1)]
                };
                let w = self.s.tail[2 * i + 1];
                let drive = if i == 0 { -accel * 5.0 } else { 0.0 };
                let a = k * (left - 2.0 * th + right) - c * w + drive - 2.0 * th.sin();
                self.s.tail[2 * i + 1] = w + h * a;
                self.s.tail[2 * i] = th + h * self.s.tail[2 * i + 1];
            }
        }
    }
}

impl PhysicsBackend for Treadmill {
    type Snapshot = TreadmillState;

    fn name(&self) -> &'static str {
        "treadmill"
    }

    fn reset(&mut self, initial: &InitialState) -> Result<(), BackendError> {
        let mut t = Treadmill::new(self.params);
        t.s.q = initial.joint_angles;
        t.s.target = initial.joint_targets;
        t.s.x = initial.body_position_m.x;
        t.s.y = initial.body_position_m.y;
        *self = t;
        Ok(())
    }

    fn set_joint_targets(&mut self, targets: &[f64; NUM_JOINTS]) {
        self.s.target = *targets;
    }

    fn step(&mut self) -> Result<(), BackendError> {
        let p = self.params;
        let dt = p.timestep_s;
        let max = p.servo_speed_rad_s * dt;
        let before = self.s.q;
        for j in 0..NUM_JOINTS {
            let dq = (self.s.target[j] - self.s.q[j]).clamp(-max, max);
            self.s.q[j] += dq;
            self.s.qdot[j] = dq / dt;
        }
        let mut v_star = 0.0;
        for leg in Leg::ALL {
            let h = joint_index(leg, JointKind::Hip);
            let r = (-(self.s.q[h] - before[h]) / dt).max(0.0);
            let l = leg.index();
            self.s.sweep[l] += (r - self.s.sweep[l]) * dt / p.sweep_filter_s;
            let s = self.s.sweep[l];
            v_star += p.gains[l] * s - p.costs[l] * s * s;
        }
        let accel = (v_star - self.s.v) / p.velocity_time_constant_s;
        self.s.v += accel * dt;
        self.s.x += self.s.v * dt;
        self.tail_step(accel);
        self.s.t += dt;
        self.s.steps += 1;
        Ok(())
    }

    fn sensors(&mut self) -> Result<SensorFrame, BackendError> {
        let s = &self.s;
        let mut torques = [0.0; NUM_JOINTS];
        for (t, qd) in torques.iter_mut().zip(&s.qdot) {
            *t = 0.002 * qd;
        }
        Ok(SensorFrame {
            sim_time_s: s.t,
            imu_velocity_body: Vector3::new(s.v, 0.0, 0.0),
            imu_gyro_body: Vector3::new(0.0, 0.0, 0.01 * s.tail[1]),
            orientation: UnitQuaternion::identity(),
            imu_position_world: Vector3::new(s.x, s.y, s.z),
            joint_positions: s.q,
            joint_velocities: s.qdot,
            joint_torques: torques,
            foot_contacts: None,
        })
    }

    fn snapshot(&mut self) -> Result<TreadmillState, BackendError> {
        Ok(self.s.clone())
    }

    fn restore(&mut self, snapshot: &TreadmillState) -> Result<(), BackendError> {
        self.s = snapshot.clone();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rat_core::env::Env;

    fn episode_return(a: [f64; 4]) -> f64 {
        let mut env = Env::new(
            Treadmill::new(TreadmillParams::default()),
            &CompiledScene::shipped("flat").unwrap(),
        );
        env.reset(0).unwrap();
        let mut total = 0.0;
        loop {
            let out = env.step(&a).unwrap();
            total += out.reward;
            if out.terminated || out.truncated {
                return total;
            }
        }
    }

    #[test]
    fn the_best_ratios_lie_inside_the_action_range() {
        let best = episode_return([0.75, 0.75, 0.3, 0.3]);
        let half = episode_return([0.5; 4]);
        let trot = episode_return([1.0; 4]);
        let still = episode_return([0.0; 4]);
        assert!(
            best > half && best > trot && half > still,
            "best {best}, half {half}, trot {trot}, still {still}"
        );
        assert!(still.abs() < 1e-9);
        // About 0.09 m/s at the optimum: 4 * 0.09 * 200 = 71.
        assert!((65.0..80.0).contains(&best), "{best}");
        // Each leg's optimum: moving one leg's ratio away from it lowers the return.
        for l in 0..4 {
            for d in [-0.25f64, 0.25] {
                let mut a: [f64; 4] = [0.75, 0.75, 0.3, 0.3];
                a[l] = (a[l] + d).clamp(0.0, 1.0);
                assert!(episode_return(a) < best, "leg {l}, {d}");
            }
        }
    }

    #[test]
    fn snapshots_and_loaded_runs_are_deterministic() {
        let p = TreadmillParams {
            load: 3,
            ..TreadmillParams::default()
        };
        let run = |b: &mut Treadmill| {
            let mut out = vec![];
            for k in 0..200 {
                b.set_joint_targets(&[(k as f64 * 0.05).sin(); NUM_JOINTS]);
                b.step().unwrap();
                out.push(b.sensors().unwrap());
            }
            out
        };
        let mut a = Treadmill::new(p);
        let snap = a.snapshot().unwrap();
        let first = run(&mut a);
        a.restore(&snap).unwrap();
        assert_eq!(run(&mut a), first);
        assert!(
            first.iter().any(|f| f.imu_gyro_body.z != 0.0),
            "the tail load moves"
        );
    }
}
