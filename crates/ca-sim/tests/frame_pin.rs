//! Pins the exact bytes of simulated lab frames (ideal render and Kinect noise, with and
//! without edge dropouts) by a 64-bit FNV-1a hash of the f32 depth bits. The hashes were
//! recorded from the renderer and sensor model before their performance work, so any change
//! of output — however small — fails here. One renderer and one noise model are reused
//! across frames, scene times and a change of the static scene (cache invalidation), and the
//! result must equal what a fresh renderer gives.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, DepthFrame, Primitive};
use ca_sim::{
    BallConfig, BoxConfig, DepthRenderer, HumanConfig, KinectConfig, KinectNoise, SceneConfig,
    World,
};
use nalgebra::{Isometry3, Point3};

/// Start pose of config/lab.toml, rad.
const START_Q_RAD: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];

/// FNV-1a, 64 bit, over the little-endian bytes of every depth value.
fn fnv1a(depth: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for d in depth {
        for b in d.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The arm at its lab start pose (URDF collision primitives) and its tool point.
fn robot() -> (Vec<Primitive>, Point3<f64>) {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = ca_kin::Chain::from_urdf_path(std::path::Path::new(urdf)).unwrap();
    let mut poses = ca_kin::LinkPoses::new(&chain);
    chain.forward(&START_Q_RAD, &mut poses);
    let mut robot = chain.primitive_buffer();
    chain.collision_primitives(&poses, &Isometry3::identity(), &mut robot);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    (robot, tool)
}

fn scene_with_crate() -> SceneConfig {
    let mut scene = SceneConfig::default();
    scene.boxes.push(BoxConfig {
        name: "crate".into(),
        center_m: [-0.3, 0.35, 0.1],
        size_m: [0.2, 0.3, 0.2],
        rpy_rad: [0.3, 0.2, 0.9],
    });
    scene
}

#[test]
fn lab_frames_keep_their_pinned_bytes() {
    let (robot, tool) = robot();
    let kinect = KinectConfig::default();
    let dropouts = KinectConfig {
        edge_dropouts: true,
        ..KinectConfig::default()
    };
    let camera = Camera::new(kinect.intrinsics()).unwrap();
    let world_from_camera = kinect.world_from_camera().unwrap();
    let ball = BallConfig {
        enabled: true,
        ..BallConfig::default()
    };
    let mut lab = World::new(&SceneConfig::default(), &HumanConfig::default(), &ball).unwrap();
    let mut crated = World::new(&scene_with_crate(), &HumanConfig::default(), &ball).unwrap();
    let mut renderer = DepthRenderer::new(&camera, &world_from_camera);
    let mut noise = KinectNoise::new(&kinect).unwrap();
    let mut noise_dropouts = KinectNoise::new(&dropouts).unwrap();
    let mut frame = DepthFrame::new(640, 480);
    let mut fresh = DepthFrame::new(640, 480);
    let mut got = Vec::new();
    // (world, scene time s, frame index): the human near the arm at 8 s, walking in at 3 s;
    // the crate scene in between and the lab again after it (static-scene change both ways).
    let cases: [(bool, u64, u64); 5] = [
        (false, 8, 240),
        (false, 3, 90),
        (true, 8, 240),
        (false, 8, 241),
        (true, 6, 180),
    ];
    for (with_crate, t_s, index) in cases {
        let world = if with_crate { &mut crated } else { &mut lab };
        world.step(t_s * 1_000_000_000, &tool);
        renderer.render(world, &robot, &mut frame).unwrap();
        DepthRenderer::new(&camera, &world_from_camera)
            .render(world, &robot, &mut fresh)
            .unwrap();
        assert_eq!(
            frame.depth_m(),
            fresh.depth_m(),
            "reused renderer = fresh one"
        );
        let ideal = fnv1a(frame.depth_m());
        let clean = frame.clone();
        noise.apply(&mut frame, index).unwrap();
        let noisy = fnv1a(frame.depth_m());
        frame.copy_from(&clean);
        noise_dropouts.apply(&mut frame, index).unwrap();
        got.push([ideal, noisy, fnv1a(frame.depth_m())]);
    }
    println!("{got:#018x?}");
    // Ideal-frame hashes recorded at b65ebb0 (before the background cache); the noisy ones
    // re-recorded deliberately when the noise switched to the per-session normal pool
    // (kinect.rs). The ideal hashes are unchanged.
    let want: [[u64; 3]; 5] = [
        [
            0xf152_9999_7a94_a3dc,
            0x76a9_6d54_7a07_8f5b,
            0x7cc9_9a21_c54b_0a66,
        ],
        [
            0x33ac_3078_42f7_7815,
            0x64c4_0ee8_adf2_3340,
            0xba65_a537_4025_481c,
        ],
        [
            0xda49_d76d_8702_a017,
            0x9c6a_a898_4dfa_9c4e,
            0x45f8_f8cf_cc7e_ac9e,
        ],
        [
            0xf152_9999_7a94_a3dc,
            0x7ed8_c83b_88d1_3b9b,
            0x55ab_7dca_3888_577c,
        ],
        [
            0x0c33_52fe_2b12_79d1,
            0x514f_07a6_df53_1afb,
            0x889c_f8b9_e989_5375,
        ],
    ];
    assert_eq!(got, want);
}
