//! Config parsing (config/lab.toml spells out the defaults) and the camera pose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_sim::{BallConfig, HandScript, HumanConfig, KinectConfig, PathScript, SceneConfig};
use nalgebra::{Point3, Vector3};
use serde::Deserialize;

#[derive(Deserialize)]
struct Lab {
    camera: KinectConfig,
    scene: SceneConfig,
    human: HumanConfig,
    ball: BallConfig,
}

#[test]
fn lab_toml_parses_and_equals_the_defaults() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/lab.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let table: toml::Table = text.parse().unwrap();
    let mut sims = toml::Table::new();
    for key in ["camera", "scene", "human", "ball"] {
        sims.insert(key.into(), table[key].clone());
    }
    let lab: Lab = sims.try_into().unwrap();
    assert_eq!(lab.camera, KinectConfig::default());
    assert_eq!(lab.scene, SceneConfig::default());
    assert_eq!(lab.human, HumanConfig::default());
    assert_eq!(lab.ball, BallConfig::default());
}

#[test]
fn unknown_keys_and_bad_modes_are_rejected() {
    assert!(toml::from_str::<KinectConfig>("fx = 500.0\nfocal = 1.0").is_err());
    assert!(toml::from_str::<HumanConfig>("[hand]\nmode = \"pursuit\"\nstart_s = 1.0\nend_s = 2.0\nmax_speed_m_s = 1.0\nmax_accel_m_s2 = 1.0\nspeed = 3.0").is_err());
    assert!(toml::from_str::<HumanConfig>("[hand]\nmode = \"teleport\"").is_err());
    let pass = "mode = \"pass\"\nfrom_m = [0.0, 0.0, 0.0]\nto_m = [1.0, 0.0, 0.0]\nspeed_m_s = 1.0\nstart_s = 0.0\ncount = 1";
    assert!(toml::from_str::<PathScript>(pass).is_ok());
    assert!(toml::from_str::<PathScript>(&format!("{pass}\nspeed = 2.0")).is_err());
    assert!(toml::from_str::<HandScript>(&format!("{pass}\nspeed = 2.0")).is_err());
    let rest: HumanConfig = toml::from_str("[hand]\nmode = \"rest\"").unwrap();
    assert_eq!(rest.hand, HandScript::Rest);
    // Serialisation round-trips (the daemon prints its default config).
    let text = toml::to_string(&HumanConfig::default()).unwrap();
    assert_eq!(
        toml::from_str::<HumanConfig>(&text).unwrap(),
        HumanConfig::default()
    );
    let text = toml::to_string(&BallConfig::default()).unwrap();
    assert_eq!(
        toml::from_str::<BallConfig>(&text).unwrap(),
        BallConfig::default()
    );
}

#[test]
fn world_from_camera_looks_at_the_target_with_a_level_horizon() {
    let cfg = KinectConfig::default();
    let pose = cfg.world_from_camera().unwrap();
    let eye = Point3::from(cfg.position_m);
    let target = Point3::from(cfg.look_at_m);
    // The optical axis (+z) passes through the target.
    let on_axis = pose * Point3::new(0.0, 0.0, (target - eye).norm());
    assert!((on_axis - target).norm() < 1e-12);
    // +x (image right) is horizontal, +y (image down) points downward in the world.
    let x = pose.rotation * Vector3::x();
    let y = pose.rotation * Vector3::y();
    assert!(x.z.abs() < 1e-12);
    assert!(y.z < 0.0);
    // Right-handed: x × y = z.
    assert!((x.cross(&y) - pose.rotation * Vector3::z()).norm() < 1e-12);
    // The camera sits 2 m from the base in the plane and 1.2 m above the table.
    assert!((eye.coords.xy().norm() - 2.0).abs() < 1e-12 && (eye.z - 1.2).abs() < 1e-12);
    let up = KinectConfig {
        look_at_m: [cfg.position_m[0], cfg.position_m[1], 0.0],
        ..cfg
    };
    assert!(up.world_from_camera().is_err());
}
