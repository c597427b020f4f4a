//! The faithful twin is not ported to PyBullet yet: compiling it (in Rust, no Python needed) is a
//! typed error naming the part.
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use rat_pybullet::{PyBulletModel, PyBulletOptions};

#[test]
fn the_faithful_twin_is_unsupported_with_the_part_named() {
    let scene = CompiledScene::faithful("flat").unwrap();
    match PyBulletModel::compile(&scene, PyBulletOptions::default()) {
        Err(BackendError::Unsupported { backend, part }) => {
            assert_eq!(backend, "pybullet");
            assert!(part.contains("tendons"), "{part}");
        }
        other => panic!("expected Unsupported, got {:?}", other.map(|_| ())),
    }
}
