//! The facade's `mujoco` feature: the backend is reachable as `rat_locomotion::mujoco` and its
//! binaries find the MuJoCo library without any variable set by hand (the root build.rs RUNPATH).
#![cfg(feature = "mujoco")]

use rat_locomotion::core::scene::CompiledScene;
use rat_locomotion::core::{Env, PhysicsBackend};
use rat_locomotion::mujoco::{MujocoBackend, MujocoModel};
use std::sync::Arc;

#[test]
fn the_facade_runs_mujoco_envs_on_one_shared_model() {
    let scene = CompiledScene::shipped("flat").unwrap();
    let model = Arc::new(MujocoModel::new(&scene).unwrap());
    let mut envs: Vec<_> = (0..2)
        .map(|_| Env::new(MujocoBackend::from_model(model.clone()).unwrap(), &scene))
        .collect();
    let mut heights = vec![];
    for env in &mut envs {
        env.reset(0).unwrap();
        let out = env.step(&[1.0; 4]).unwrap();
        assert!(!out.terminated);
        heights.push(out.info.body_position_m.z);
        assert_eq!(env.backend().name(), "mujoco");
    }
    assert_eq!(heights[0].to_bits(), heights[1].to_bits());
    assert!((0.05..0.09).contains(&heights[0]), "{}", heights[0]);
}
