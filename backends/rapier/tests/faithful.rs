//! The faithful twin is not ported to Rapier yet: compiling it is a typed error naming the part.
use rat_core::error::BackendError;
use rat_core::scene::CompiledScene;
use rat_rapier::{RapierModel, RapierSettings};

#[test]
fn the_faithful_twin_is_unsupported_with_the_part_named() {
    let scene = CompiledScene::faithful("flat").unwrap();
    match RapierModel::new(&scene, RapierSettings::default()) {
        Err(BackendError::Unsupported { backend, part }) => {
            assert_eq!(backend, "rapier");
            assert!(part.contains("tendons"), "{part}");
        }
        other => panic!("expected Unsupported, got {:?}", other.map(|_| ())),
    }
}
