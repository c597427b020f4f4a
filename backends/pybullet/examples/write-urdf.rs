//! Writes the generated URDF of the shipped robot into `models/generated/pybullet/rat.urdf`.
//!
//! ```sh
//! cargo run -p rat-pybullet --example write-urdf
//! ```
use rat_core::model::RobotModel;
use rat_core::spec::RobotSpec;
use rat_pybullet::urdf::{GENERATED_URDF_PATH, robot_urdf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = RobotModel::compile(&RobotSpec::shipped())?;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(GENERATED_URDF_PATH);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&path, robot_urdf(&model)?)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
