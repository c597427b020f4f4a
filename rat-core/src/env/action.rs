//! Action adapters: how an action becomes joint targets, one adapter per action space.
//!
//! An [`ActionAdapter`] owns what differs between the action spaces: the physics steps per RL step,
//! the action's length, bounds and validation, the joint targets of every physics step and the
//! action part of the observation. The env's loop calls the adapter and never asks which space it
//! runs in.

use crate::error::{EnvError, KinematicsError};
use crate::leg::NUM_JOINTS;
use crate::mapping::{ActionMapper, Mapped, STEP_BATCH};
use crate::scene::CompiledScene;
use crate::spec::ActionSpace;

/// How an action space drives the robot (see the module docs).
///
/// Per RL step the env calls [`validate`](Self::validate), then [`begin`](Self::begin) once, then
/// [`targets`](Self::targets) before each of the [`physics_steps`](Self::physics_steps) physics steps.
pub(crate) trait ActionAdapter: Send {
    /// The action space this adapter implements.
    fn space(&self) -> ActionSpace;

    /// Physics steps per RL step.
    fn physics_steps(&self) -> u32;

    /// RL steps until truncation for an episode of `max_rl_steps` time clusters (the spec's
    /// `episode.max_rl_steps`): every space lasts the same simulated time.
    fn max_steps(&self, max_rl_steps: u32) -> u64;

    /// Number of action components.
    fn action_dim(&self) -> usize {
        self.space().action_dim()
    }

    /// Bounds `(low, high)` of every action component.
    fn bounds(&self) -> (f64, f64) {
        self.space().action_bounds()
    }

    /// Checks an action before anything is simulated.
    ///
    /// # Errors
    /// [`EnvError::ActionLength`] for a wrong length, [`EnvError::ActionNotFinite`] for a NaN or
    /// infinite component, [`EnvError::ActionOutOfRange`] for one outside [`bounds`](Self::bounds).
    fn validate(&self, action: &[f64]) -> Result<(), EnvError> {
        let expected = self.action_dim();
        if action.len() != expected {
            return Err(EnvError::ActionLength {
                expected,
                got: action.len(),
                space: self.space(),
            });
        }
        let (low, high) = self.bounds();
        for (index, &value) in action.iter().enumerate() {
            if !value.is_finite() {
                return Err(EnvError::ActionNotFinite { index, value });
            }
            if !(low..=high).contains(&value) {
                return Err(EnvError::ActionOutOfRange {
                    index,
                    value,
                    low,
                    high,
                });
            }
        }
        Ok(())
    }

    /// Starts an RL step with a validated `action`; returns the motor signals clipped once for the
    /// whole step (those of [`targets`](Self::targets) come on top).
    fn begin(&mut self, mapper: &ActionMapper, action: &[f64]) -> u32;

    /// Writes the joint targets (rad) for the physics step at `gait_step` (physics steps since the
    /// gait started) into `out`; returns the motor signals clipped to reach them (eq. 1).
    ///
    /// # Errors
    /// [`KinematicsError`] when a foot target is out of reach (impossible for validated actions).
    fn targets(
        &mut self,
        mapper: &ActionMapper,
        gait_step: u64,
        out: &mut [f64; NUM_JOINTS],
    ) -> Result<u32, KinematicsError>;

    /// Writes the observation's action part (the first [`action_dim`](Self::action_dim) values).
    fn observe(&self, action: &[f64], out: &mut [f64]) {
        out[..action.len()].copy_from_slice(action);
    }
}

/// The paper's action space: 4 radius ratios `a_t` in `[0, 1]` held for one time cluster of
/// `n_step` physics steps, mapped every physics step through the [`ActionMapper`] (eq. 2-8).
///
/// The action is fixed over the cluster, so the targets of [`STEP_BATCH`] consecutive physics
/// steps are mapped at once ([`ActionMapper::map_steps`], the same bits as one step at a time)
/// and served from a small inline buffer: no allocation, at a fraction of the per-step cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HierarchicalAdapter {
    n_step: u32,
    ratios: [f64; 4],
    /// Targets and clip counts of gait steps `batch_start ..` (valid while `batch_valid`).
    batch: [([f64; NUM_JOINTS], u32); STEP_BATCH],
    batch_start: u64,
    batch_valid: bool,
}

impl HierarchicalAdapter {
    /// The adapter of `scene`'s time cluster.
    pub(crate) fn new(scene: &CompiledScene) -> Self {
        HierarchicalAdapter {
            n_step: scene.cluster().n_step(),
            ratios: [0.0; 4],
            batch: [([0.0; NUM_JOINTS], 0); STEP_BATCH],
            batch_start: 0,
            batch_valid: false,
        }
    }
}

impl ActionAdapter for HierarchicalAdapter {
    fn space(&self) -> ActionSpace {
        ActionSpace::Hierarchical
    }

    fn physics_steps(&self) -> u32 {
        self.n_step
    }

    fn max_steps(&self, max_rl_steps: u32) -> u64 {
        u64::from(max_rl_steps)
    }

    #[inline]
    fn begin(&mut self, _: &ActionMapper, action: &[f64]) -> u32 {
        self.ratios = [action[0], action[1], action[2], action[3]];
        self.batch_valid = false;
        0
    }

    #[inline(always)]
    fn targets(
        &mut self,
        mapper: &ActionMapper,
        gait_step: u64,
        out: &mut [f64; NUM_JOINTS],
    ) -> Result<u32, KinematicsError> {
        let b = gait_step.wrapping_sub(self.batch_start);
        if self.batch_valid && b < STEP_BATCH as u64 {
            let (t, n) = self.batch[b as usize];
            *out = t;
            return Ok(n);
        }
        let mut m = [Mapped::default(); STEP_BATCH];
        if mapper.map_steps(gait_step, self.ratios, &mut m).is_err() {
            // A later step of the batch may be the unreachable one: this step alone, so that
            // the error comes at the step it belongs to.
            self.batch_valid = false;
            let mut one = Mapped::default();
            mapper.map_into(gait_step, self.ratios, &mut one)?;
            *out = one.targets;
            return Ok(one.clipped);
        }
        for (slot, mb) in self.batch.iter_mut().zip(&m) {
            *slot = (mb.targets, mb.clipped);
        }
        self.batch_start = gait_step;
        self.batch_valid = true;
        *out = m[0].targets;
        Ok(m[0].clipped)
    }
}

/// The paper's baseline: 8 motor signals in `[-1, 1]`, scaled to the command range, clipped
/// (eq. 1) and sent through the transmission; one physics step per RL step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointAdapter {
    n_step: u32,
    targets: [f64; NUM_JOINTS],
}

impl JointAdapter {
    /// The adapter of `scene` (its time cluster sets the episode length).
    pub(crate) fn new(scene: &CompiledScene) -> Self {
        JointAdapter {
            n_step: scene.cluster().n_step(),
            targets: [0.0; NUM_JOINTS],
        }
    }
}

impl ActionAdapter for JointAdapter {
    fn space(&self) -> ActionSpace {
        ActionSpace::Joint
    }

    fn physics_steps(&self) -> u32 {
        1
    }

    fn max_steps(&self, max_rl_steps: u32) -> u64 {
        u64::from(max_rl_steps) * u64::from(self.n_step)
    }

    #[inline]
    fn begin(&mut self, mapper: &ActionMapper, action: &[f64]) -> u32 {
        let (lo, hi) = mapper.command_range();
        let mut m = [0.0; NUM_JOINTS];
        for (mi, ai) in m.iter_mut().zip(action) {
            *mi = lo + (ai + 1.0) * 0.5 * (hi - lo);
        }
        let (targets, clipped) = mapper.motors_to_targets(&m);
        self.targets = targets;
        clipped
    }

    #[inline(always)]
    fn targets(
        &mut self,
        _: &ActionMapper,
        _: u64,
        out: &mut [f64; NUM_JOINTS],
    ) -> Result<u32, KinematicsError> {
        *out = self.targets;
        Ok(0)
    }
}

/// The adapter of an env: one of the two, dispatched statically on the hot path.
#[derive(Debug, Clone, Copy, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "one adapter per env, held inline: the hierarchical one's step buffer must not allocate"
)]
pub(crate) enum Adapter {
    Hierarchical(HierarchicalAdapter),
    Joint(JointAdapter),
}

impl Adapter {
    /// The adapter of `scene`'s action space (the one place the space is matched).
    pub(crate) fn new(scene: &CompiledScene) -> Adapter {
        match scene.env().action_space {
            ActionSpace::Hierarchical => Adapter::Hierarchical(HierarchicalAdapter::new(scene)),
            ActionSpace::Joint => Adapter::Joint(JointAdapter::new(scene)),
        }
    }

    #[inline]
    fn get(&self) -> &dyn ActionAdapter {
        match self {
            Adapter::Hierarchical(a) => a,
            Adapter::Joint(a) => a,
        }
    }
}

impl ActionAdapter for Adapter {
    fn space(&self) -> ActionSpace {
        self.get().space()
    }

    fn physics_steps(&self) -> u32 {
        self.get().physics_steps()
    }

    fn max_steps(&self, max_rl_steps: u32) -> u64 {
        self.get().max_steps(max_rl_steps)
    }

    #[inline]
    fn begin(&mut self, mapper: &ActionMapper, action: &[f64]) -> u32 {
        match self {
            Adapter::Hierarchical(a) => a.begin(mapper, action),
            Adapter::Joint(a) => a.begin(mapper, action),
        }
    }

    #[inline(always)]
    fn targets(
        &mut self,
        mapper: &ActionMapper,
        gait_step: u64,
        out: &mut [f64; NUM_JOINTS],
    ) -> Result<u32, KinematicsError> {
        match self {
            Adapter::Hierarchical(a) => a.targets(mapper, gait_step, out),
            Adapter::Joint(a) => a.targets(mapper, gait_step, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hierarchical_maps_every_physics_step_and_joint_holds_its_targets() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let mut h = HierarchicalAdapter::new(&scene);
        assert_eq!(
            (h.action_dim(), h.physics_steps(), h.max_steps(200)),
            (4, 47, 200)
        );
        assert_eq!(h.begin(scene.mapper(), &[1.0, 0.5, 0.25, 0.0]), 0);
        for k in [0, 1, 46, 375, 376] {
            let mut targets = [0.0; NUM_JOINTS];
            let clipped = h.targets(scene.mapper(), k, &mut targets).unwrap();
            let m = scene.mapper().map(k, [1.0, 0.5, 0.25, 0.0]).unwrap();
            assert_eq!((targets, clipped), (m.targets, m.clipped));
        }
        let mut j = JointAdapter::new(&scene);
        assert_eq!(
            (j.action_dim(), j.physics_steps(), j.max_steps(200)),
            (8, 1, 200 * 47)
        );
        assert_eq!(j.bounds(), (-1.0, 1.0));
        let a = [1.0, -1.0, 0.0, 0.5, -0.5, 1.0, 0.0, 0.0];
        let clipped = j.begin(scene.mapper(), &a);
        let (lo, hi) = scene.mapper().command_range();
        let m = a.map(|a| lo + (a + 1.0) * 0.5 * (hi - lo));
        let mut targets = [0.0; NUM_JOINTS];
        assert_eq!(j.targets(scene.mapper(), 7, &mut targets), Ok(0));
        assert_eq!((targets, clipped), scene.mapper().motors_to_targets(&m));
        let mut obs = [9.0; 10];
        j.observe(&a, &mut obs);
        assert_eq!(&obs[..8], &a);
        assert_eq!(obs[8], 9.0);
    }

    #[test]
    fn batched_targets_are_the_mappers_bit_for_bit_over_rl_steps() {
        // Consecutive RL steps with changing actions, on both twins, the way the env calls the
        // adapter: `begin`, then every physics step of the cluster in order.
        for scene in [
            CompiledScene::shipped("flat").unwrap(),
            CompiledScene::new(
                crate::spec::Scene::shipped("flat").unwrap(),
                crate::spec::EnvSpec::faithful(),
            )
            .unwrap(),
        ] {
            let mut h = HierarchicalAdapter::new(&scene);
            let n = u64::from(h.physics_steps());
            let mut k = 0u64;
            for step in 0..20u64 {
                let a = [0.05 * step as f64, 1.0 - 0.05 * step as f64, 0.5, 1.0];
                h.begin(scene.mapper(), &a);
                for _ in 0..n {
                    let mut targets = [0.0; NUM_JOINTS];
                    let clipped = h.targets(scene.mapper(), k, &mut targets).unwrap();
                    let m = scene.mapper().map_reference(k, a).unwrap();
                    assert_eq!(targets.map(f64::to_bits), m.targets.map(f64::to_bits));
                    assert_eq!(clipped, m.clipped);
                    k += 1;
                }
            }
        }
    }

    #[test]
    fn validation_names_the_space_and_the_component() {
        let scene = CompiledScene::shipped("flat").unwrap();
        let a = Adapter::new(&scene);
        assert_eq!(a.space(), ActionSpace::Hierarchical);
        assert_eq!(
            a.validate(&[0.5; 8]),
            Err(EnvError::ActionLength {
                expected: 4,
                got: 8,
                space: ActionSpace::Hierarchical
            })
        );
        assert!(matches!(
            a.validate(&[0.5, 0.5, f64::INFINITY, 0.5]),
            Err(EnvError::ActionNotFinite { index: 2, .. })
        ));
        assert!(a.validate(&[0.0, 1.0, 0.5, 0.5]).is_ok());
    }
}
