use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::spec::{EnvSpec, Scene};
use rat_pybullet::{PyBulletBackend, PyBulletOptions, ServoMode};
fn main() {
    let mode: ServoMode = std::env::args().nth(1).unwrap_or("emulated".into()).parse().unwrap();
    let z: f64 = std::env::args().nth(2).unwrap_or("1.0".into()).parse().unwrap();
    let scene = Scene::shipped("flat").unwrap();
    let b = PyBulletBackend::with_options(&scene, PyBulletOptions { servo: mode, ..Default::default() }).unwrap();
    let mut env = Env::new(b, &scene, &EnvSpec::shipped()).unwrap();
    let mut init = env.initial_state(0);
    if z > 0.0 { init.body_position_m.z = z; }
    let mapper = env.mapper().clone();
    let s = env.backend().servos()[1];
    println!("{s:?}");
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    for k in 0..400u64 {
        let m = mapper.map(k, [1.0; 4]).unwrap();
        b.set_joint_targets(&m.targets);
        let before = b.sensors().unwrap();
        let cmd = s.emulate(m.targets[1], before.joint_positions[1], before.joint_velocities[1], 0.002);
        b.step().unwrap();
        let f = b.sensors().unwrap();
        if k % 5 == 0 { println!("{k} tgt {:.4} q {:.4} v {:.4} vcmd {:.4} tau {:.4} z {:.4}", m.targets[1], f.joint_positions[1], f.joint_velocities[1], cmd.velocity, f.joint_torques[1], f.imu_position_world.z); }
    }
}
