//! The generated MJCF: checked-in files, MuJoCo's own loader, conventions, sensors.
use rat_core::PhysicsBackend;
use rat_core::nalgebra::{UnitQuaternion, Vector3};
use rat_core::scene::CompiledScene;
use rat_core::spec::{EnvSpec, Obstacle, Scene, TerrainShape};
use rat_mujoco::{MujocoBackend, MujocoModel, export};

#[test]
fn checked_in_models_match_the_specs() {
    let dir = export::default_dir();
    let drifted = export::drifted(&dir).unwrap();
    assert!(
        drifted.is_empty(),
        "{drifted:?} in {} differ from what the specs generate; regenerate them with \
         `cargo run -p rat-bench --features mujoco -- export-models`",
        dir.display()
    );
}

#[test]
fn drift_is_detected() {
    let dir = std::env::temp_dir().join(format!("rat-mujoco-drift-{}", std::process::id()));
    export::write_shipped(&dir).unwrap();
    assert!(export::drifted(&dir).unwrap().is_empty());
    let path = dir.join("logs.xml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("kp=\"300\"", "kp=\"301\"");
    std::fs::write(&path, text).unwrap();
    std::fs::remove_file(dir.join("flat.xml")).unwrap();
    let mut d = export::drifted(&dir).unwrap();
    d.sort();
    assert_eq!(d, ["flat.xml", "logs.xml"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The files open with MuJoCo's own Python bindings from the project's venv (which the build
/// needs anyway: it provides the library).
#[test]
fn generated_files_load_in_mujocos_python_bindings() {
    let root = export::default_dir().join("../../..");
    let python = root.join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} missing: run scripts/setup-venv.sh",
        python.display()
    );
    let files: Vec<String> = export::shipped_models()
        .unwrap()
        .into_iter()
        .map(|(name, _)| export::default_dir().join(name).display().to_string())
        .collect();
    let script = "import sys, mujoco\nfor f in sys.argv[1:]:\n    m = mujoco.MjModel.from_xml_path(f)\n    assert m.nu == 8 and m.nbody == 10, (f, m.nu, m.nbody)\nprint(len(sys.argv) - 1)";
    let out = std::process::Command::new(&python)
        .arg("-c")
        .arg(script)
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "5");
}

/// The spec's `rpy_deg` means `R = Rz(yaw) Ry(pitch) Rx(roll)`; MuJoCo must place the geom so.
#[test]
fn terrain_euler_angles_follow_the_spec_convention() {
    let mut scene = Scene::shipped("flat").unwrap();
    for (k, (shape, rpy)) in [
        (
            TerrainShape::Box {
                half_extents_m: [0.1, 0.2, 0.05],
            },
            [30.0, 20.0, 40.0],
        ),
        (
            TerrainShape::Cylinder {
                radius_m: 0.05,
                half_length_m: 0.3,
            },
            [90.0, 0.0, 25.0],
        ),
        (
            TerrainShape::Box {
                half_extents_m: [0.1, 0.2, 0.05],
            },
            [-15.0, 70.0, -120.0],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        scene.terrain.obstacles.push(Obstacle {
            name: format!("o{k}"),
            shape,
            position_m: [1.0 + k as f64, 0.5, 0.1],
            rpy_deg: rpy,
            friction: None,
        });
    }
    let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
    let model = MujocoModel::new(&scene).unwrap();
    let mj = model.mj();
    for o in &scene.terrain().obstacles {
        let id = mj
            .name_to_id(mujoco_rs_obj_geom(), &rat_mujoco::names::obstacle(&o.name))
            .unwrap();
        let q = mj.geom_quat()[id];
        let got = UnitQuaternion::from_quaternion(rat_core::nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        let want = UnitQuaternion::from_rotation_matrix(&o.rotation());
        assert!(
            got.angle_to(&want) < 1e-9,
            "{}: MuJoCo {got:?}, spec {want:?}",
            o.name
        );
        let p = mj.geom_pos()[id];
        assert_eq!(Vector3::from(p), Vector3::from(o.position_m));
    }
}

fn mujoco_rs_obj_geom() -> rat_mujoco::mujoco_rs::prelude::MjtObjBase {
    rat_mujoco::mujoco_rs::prelude::MjtObjBase::mjOBJ_GEOM
}

/// Masses and inertias reach MuJoCo unchanged.
#[test]
fn bodies_carry_the_compiled_masses() {
    let model = MujocoModel::new(&CompiledScene::shipped("flat").unwrap()).unwrap();
    let mj = model.mj();
    let robot = model.robot();
    let total: f64 = mj.body_mass().iter().sum();
    assert!((total - robot.total_mass_kg()).abs() < 1e-12, "{total}");
    for (k, b) in robot.bodies.iter().enumerate() {
        // Body 0 of MuJoCo is the world.
        assert!(
            (mj.body_mass()[k + 1] - b.mass_kg).abs() < 1e-15,
            "{}",
            b.name
        );
        let (principal, _) = b.principal_inertia();
        let mut want: Vec<f64> = principal.iter().copied().collect();
        let mut got: Vec<f64> = mj.body_inertia()[k + 1].to_vec();
        want.sort_by(f64::total_cmp);
        got.sort_by(f64::total_cmp);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= 1e-9 * w.abs().max(1e-12),
                "{}: {got:?} vs {want:?}",
                b.name
            );
        }
    }
    assert_eq!(mj.ffi().opt.timestep, 0.002);
}

/// What `sensors()` derives from qpos/qvel equals MuJoCo's own IMU sensors once `sensordata`
/// describes the same state (after `mj_forward`).
#[test]
fn sensors_agree_with_the_mjcf_sensors_after_forward() {
    for imu in [[0.0, 0.0, 0.0], [0.02, -0.005, 0.01]] {
        let mut scene = Scene::shipped("logs").unwrap();
        scene.robot.trunk.imu_position_m = imu;
        let scene = CompiledScene::new(scene, EnvSpec::shipped()).unwrap();
        let backend = MujocoBackend::new(&scene).unwrap();
        let mut env = rat_core::Env::new(backend, &scene);
        env.reset(0).unwrap();
        let mut checked = 0;
        for _ in 0..12 {
            env.step(&[1.0; 4]).unwrap();
            let b = env.backend_mut();
            let before = b.sensors().unwrap();
            b.forward().unwrap();
            let after = b.sensors().unwrap();
            assert_eq!(
                before.imu_position_world, after.imu_position_world,
                "forward must not move the state"
            );
            let (pos, quat, vel, gyro) = b.mjcf_imu();
            assert!(
                (pos - after.imu_position_world).norm() < 1e-12,
                "{pos:?} vs {:?}",
                after.imu_position_world
            );
            assert!(quat.angle_to(&after.orientation) < 1e-9);
            assert!(
                (vel - after.imu_velocity_body).norm() < 1e-9 * (1.0 + vel.norm()),
                "{vel:?} vs {:?}",
                after.imu_velocity_body
            );
            assert!((gyro - after.imu_gyro_body).norm() < 1e-9 * (1.0 + gyro.norm()));
            // Touch sensors and contacts agree about which feet are down.
            let touch = b.touch_forces();
            let contacts = after.foot_contacts.unwrap();
            for k in 0..4 {
                if touch[k] > 1e-6 {
                    assert!(
                        contacts[k],
                        "foot {k} pushes {} N but has no contact",
                        touch[k]
                    );
                }
            }
            checked += 1;
        }
        assert_eq!(checked, 12);
    }
}
