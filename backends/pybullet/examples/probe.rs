use pyo3::prelude::*;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::spec::{EnvSpec, Scene};
use rat_pybullet::{PyBulletBackend, PyBulletOptions, ServoMode};
fn main() {
    let terrain = std::env::args().nth(1).unwrap_or("flat".into());
    let mode: ServoMode = std::env::args().nth(2).unwrap_or("emulated".into()).parse().unwrap();
    let mut scene = Scene::shipped(&terrain).unwrap();
    if let Ok(path) = std::env::var("ROBOT") { scene.robot = rat_core::spec::RobotSpec::load(path).unwrap(); }
    let iters: u32 = std::env::var("ITERS").ok().and_then(|v| v.parse().ok()).unwrap_or(50);
    let b = PyBulletBackend::with_options(&scene, PyBulletOptions { servo: mode, solver_iterations: iters }).unwrap();
    if let Ok(code) = std::env::var("PYCODE") {
        let robot = b.robot_body();
        b.with_pybullet(|py, p, cid| {
            let g = pyo3::types::PyDict::new(py);
            use pyo3::types::PyDictMethods;
            g.set_item("p", p).unwrap(); g.set_item("cid", cid).unwrap(); g.set_item("robot", robot).unwrap();
            py.run(&std::ffi::CString::new(code).unwrap(), Some(&g), None).unwrap();
        }).unwrap();
    }
    let mut env = Env::new(b, &scene, &EnvSpec::shipped()).unwrap();
    let init = env.initial_state(0);
    let b = env.backend_mut();
    b.reset(&init).unwrap();
    b.set_joint_targets(&init.joint_targets);
    let nstand = if std::env::var("SKIP_STAND").is_ok() { 0 } else { 1000 };
    for k in 0..nstand {
        b.step().unwrap();
        let f = b.sensors().unwrap();
        if k % 100 == 99 { println!("{k} z={:.5} v={:.5} c={:?} q0={:.4} t0={:.4} tau={:.4?}", f.imu_position_world.z, f.imu_velocity_world().norm(), f.foot_contacts, f.joint_positions[0], init.joint_targets[0], f.joint_torques); }
    }
    env.set_tracing(true);
    let t = std::time::Instant::now();
    let (_, info) = env.reset(0).unwrap();
    let mut dist = 0.0; let mut passed = false; let mut term = None;
    let mut tally = std::collections::BTreeMap::new();
    for _ in 0..200 { let o = env.step(&[1.0;4]).unwrap();
        let robot = env.backend().robot_body();
        let links: Vec<i32> = env.backend().with_pybullet(|py, p, cid| {
            let r = p.call_method1("getContactPoints", (robot, -1, -2, -2, cid)).unwrap();
            let v: Vec<Vec<Bound<'_, PyAny>>> = r.extract().unwrap_or_default();
            let _ = py;
            v.into_iter().filter(|c| c[8].extract::<f64>().unwrap() < 1e-4).map(|c| c[3].extract::<i32>().unwrap()).collect()
        }).unwrap();
        for l in links { *tally.entry(l).or_insert(0) += 1; } dist = o.info.forward_distance_m; passed = o.info.passed; if o.terminated { term = o.info.termination; break; } }
    println!("contacts per link (sampled per cluster): {tally:?}");
    let tr = env.trace().unwrap();
    let mut rms = [0.0; 8]; let mut n = 0.0;
    for s in tr.iter().filter(|s| s.rl_step > 10) { n += 1.0; for j in 0..8 { rms[j] += (s.joint_positions[j] - s.joint_targets[j]).powi(2); } }
    println!("rms tracking error (rad): {:.4?}", rms.map(|x| (x / n).sqrt()));
    println!("start {:?} dist {dist:.3} speed {:.3} passed {passed} term {term:?} wall {:.2}s", info.start_position_m, dist / 18.8, t.elapsed().as_secs_f64());
}
