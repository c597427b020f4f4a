//! Step cost of the faithful twin against the rigid twin on flat ground, standing after the
//! settle: the backend's full step (servo law, spring and tendon torques, `stepSimulation`, state
//! read-back), and the faithful layer's extra pybullet calls alone, in thread CPU time.
//!
//!     cargo run --release -p rat-pybullet --example faithful_step_cost
use pyo3::prelude::*;
use rat_core::backend::PhysicsBackend;
use rat_core::env::Env;
use rat_core::scene::CompiledScene;
use rat_pybullet::PyBulletBackend;

fn cpu() -> f64 {
    rat_core::timing::thread_cpu_seconds().expect("thread CPU clock")
}

fn measure(name: &str, scene: &CompiledScene, n: u32) -> f64 {
    let mut env = Env::new(PyBulletBackend::new(scene).unwrap(), scene);
    env.reset(0).unwrap();
    let b = env.backend_mut();
    let snap = b.snapshot().unwrap();
    let t = cpu();
    for _ in 0..n {
        b.step().unwrap();
    }
    let full = (cpu() - t) / f64::from(n);
    b.restore(&snap).unwrap();
    // The faithful layer's extra pybullet calls per step, alone: the passive joints' torque
    // command and the passive joints' share of `getJointStates`.
    let (robot, servos, passive) = (
        b.robot_body(),
        b.joint_indices(),
        b.passive_indices().to_vec(),
    );
    let extra = b
        .with_pybullet(|_, p, cid| -> PyResult<f64> {
            if passive.is_empty() {
                return Ok(0.0);
            }
            let smc = p.getattr("setJointMotorControlArray")?;
            let js = p.getattr("getJointStates")?;
            let torque: i32 = p.getattr("TORQUE_CONTROL")?.extract()?;
            let all: Vec<i32> = servos.iter().chain(&passive).copied().collect();
            let zeros = vec![0.0; passive.len()];
            let t = cpu();
            for _ in 0..n {
                js.call1((robot, servos.to_vec(), cid))?;
            }
            let eight = cpu() - t;
            let t = cpu();
            for _ in 0..n {
                smc.call1((
                    robot,
                    passive.clone(),
                    torque,
                    zeros.clone(),
                    zeros.clone(),
                    zeros.clone(),
                    zeros.clone(),
                    zeros.clone(),
                    cid,
                ))?;
                js.call1((robot, all.clone(), cid))?;
            }
            Ok((cpu() - t - eight) / f64::from(n))
        })
        .unwrap()
        .unwrap();
    println!(
        "{name}: backend step {:.1} us (standing after the settle); the faithful layer's extra pybullet calls {:.1} us",
        1e6 * full,
        1e6 * extra,
    );
    full
}

fn main() {
    let n = 3000;
    let rigid = measure("rigid twin", &CompiledScene::shipped("flat").unwrap(), n);
    let faithful = measure(
        "faithful twin",
        &CompiledScene::faithful("flat").unwrap(),
        n,
    );
    println!("faithful / rigid: {:.2}x", faithful / rigid);
}
