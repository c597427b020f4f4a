//! The checked-in URDF is what the spec generates, and pybullet loads it as the model says.
use rat_core::model::RobotModel;
use rat_core::scene::CompiledScene;
use rat_core::spec::RobotSpec;
use rat_pybullet::PyBulletBackend;
use rat_pybullet::urdf::{GENERATED_URDF_PATH, principal_frame, robot_urdf};

fn model() -> RobotModel {
    RobotModel::compile(&RobotSpec::shipped()).unwrap()
}

#[test]
fn checked_in_urdf_matches_the_spec() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(GENERATED_URDF_PATH);
    let on_disk =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let generated = robot_urdf(&model()).unwrap();
    if on_disk != generated {
        let line = on_disk
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .map(|i| i + 1);
        panic!(
            "{GENERATED_URDF_PATH} drifted from the robot spec (first differing line: {line:?}); regenerate it with `cargo run -p rat-pybullet --example write-urdf`"
        );
    }
}

#[test]
fn pybullet_loads_the_model_masses_and_inertias() {
    let m = model();
    let b = PyBulletBackend::new(&CompiledScene::shipped("flat").unwrap()).unwrap();
    let robot = b.robot_body();
    let loaded: Vec<(String, f64, [f64; 3])> = b
        .with_pybullet(|_py, p, cid| {
            use pyo3::prelude::*;
            let n: i32 = p
                .call_method1("getNumJoints", (robot, cid))
                .unwrap()
                .extract()
                .unwrap();
            (-1..n)
                .map(|link| {
                    let name = if link < 0 {
                        "trunk".to_string()
                    } else {
                        let info = p.call_method1("getJointInfo", (robot, link, cid)).unwrap();
                        String::from_utf8(info.get_item(12).unwrap().extract::<Vec<u8>>().unwrap())
                            .unwrap()
                    };
                    let d = p
                        .call_method1("getDynamicsInfo", (robot, link, cid))
                        .unwrap();
                    (
                        name,
                        d.get_item(0).unwrap().extract().unwrap(),
                        d.get_item(2).unwrap().extract().unwrap(),
                    )
                })
                .collect()
        })
        .unwrap();
    let mut total = 0.0;
    for (name, mass, diag) in &loaded {
        total += mass;
        if let Some(body) = m.bodies.iter().find(|b| &b.name == name) {
            let (moments, _) = principal_frame(&body.inertia);
            assert!(
                (mass - body.mass_kg).abs() < 1e-12,
                "{name}: {mass} kg vs {}",
                body.mass_kg
            );
            for k in 0..3 {
                assert!(
                    (diag[k] - moments[k]).abs() <= 1e-9 * moments[k],
                    "{name}: inertia {diag:?} vs {moments:?}"
                );
            }
        } else {
            assert!(name.ends_with("_foot") && *mass == 0.0, "{name}: {mass}");
        }
    }
    assert!((total - m.total_mass_kg()).abs() < 1e-12, "{total}");
    let (com, _) = b.base_inertial_frame();
    assert!(
        (com - m.bodies[0].com).norm() < 1e-9,
        "{com} vs {}",
        m.bodies[0].com
    );
}
