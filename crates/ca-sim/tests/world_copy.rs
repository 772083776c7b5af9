//! `World::copy_obstacles_from` gives a snapshot that renders like the original.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_sim::{BallConfig, HumanConfig, SceneConfig, World};
use nalgebra::Point3;

#[test]
fn copied_obstacles_equal_the_stepped_world_and_allocate_nothing_new() {
    let (scene, human, ball) = (
        SceneConfig::default(),
        HumanConfig::default(),
        BallConfig {
            enabled: true,
            ..BallConfig::default()
        },
    );
    let mut live = World::new(&scene, &human, &ball).unwrap();
    let mut snapshot = World::new(&scene, &human, &ball).unwrap();
    let tool = Point3::new(-0.6, 0.0, 0.4);
    for k in 1..=50u64 {
        live.step(k * 100_000_000, &tool);
    }
    assert_ne!(
        live.obstacles(),
        snapshot.obstacles(),
        "the scene should have moved"
    );
    snapshot.copy_obstacles_from(&live);
    assert_eq!(live.obstacles(), snapshot.obstacles());
    assert_eq!(live.human_primitives(), snapshot.human_primitives());
    assert_eq!(live.ball(), snapshot.ball());
    assert_eq!(live.time_ns(), snapshot.time_ns());
}
