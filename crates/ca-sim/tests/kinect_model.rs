//! The Kinect model: measured spread on flat walls matches the model, determinism by seed,
//! range clipping, the noise switch and edge dropouts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, DepthFrame};
use ca_sim::{
    BallConfig, DepthRenderer, HumanConfig, KinectConfig, KinectNoise, PlaneConfig, SceneConfig,
    SphereConfig, World,
};
use nalgebra::Isometry3;

fn wall_scene(z_m: f64) -> SceneConfig {
    SceneConfig {
        planes: vec![PlaneConfig {
            name: "wall".into(),
            point_m: [0.0, 0.0, z_m],
            normal: [0.0, 0.0, -1.0],
        }],
        boxes: vec![],
        spheres: vec![],
        capsules: vec![],
    }
}

fn ideal(scene: &SceneConfig, kinect: &KinectConfig) -> DepthFrame {
    let human = HumanConfig {
        enabled: false,
        ..HumanConfig::default()
    };
    let world = World::new(scene, &human, &BallConfig::default()).unwrap();
    let camera = Camera::new(kinect.intrinsics()).unwrap();
    let mut renderer = DepthRenderer::new(&camera, &Isometry3::identity());
    let mut frame = DepthFrame::new(kinect.width, kinect.height);
    renderer.render(&world, &[], &mut frame).unwrap();
    frame
}

/// Per-pixel standard deviation over `frames` noisy frames, pooled (RMS) over a 100×100
/// patch.
fn measured_spread_m(z_m: f64, frames: u64) -> f64 {
    let kinect = KinectConfig::default();
    let clean = ideal(&wall_scene(z_m), &kinect);
    let mut model = KinectNoise::new(&kinect).unwrap();
    let patch: Vec<usize> = (190..290)
        .flat_map(|v| (270..370).map(move |u| v * 640 + u))
        .collect();
    let mut sum = vec![0.0_f64; patch.len()];
    let mut sum_sq = vec![0.0_f64; patch.len()];
    let mut frame = DepthFrame::new(640, 480);
    for k in 0..frames {
        frame.copy_from(&clean);
        model.apply(&mut frame, k).unwrap();
        for (i, &p) in patch.iter().enumerate() {
            let d = f64::from(frame.depth_m()[p]);
            assert!(d > 0.0);
            sum[i] += d;
            sum_sq[i] += d * d;
        }
    }
    let n = frames as f64;
    let var: f64 = sum
        .iter()
        .zip(&sum_sq)
        .map(|(s, s2)| (s2 - s * s / n) / (n - 1.0))
        .sum::<f64>()
        / patch.len() as f64;
    var.sqrt()
}

#[test]
fn spread_on_flat_walls_matches_the_noise_model_within_15_percent() {
    let model = KinectNoise::new(&KinectConfig::default()).unwrap();
    for z in [1.0, 2.0, 3.0] {
        let measured = measured_spread_m(z, 24);
        // σ_total = √(σ_z² + Δz²/12): axial noise plus the uniform quantisation error.
        let expected = model.expected_spread_m(z);
        let ratio = measured / expected;
        println!("z = {z} m: measured {measured:.5} m, model {expected:.5} m (sigma_z {:.5}), ratio {ratio:.3}", model.axial_sigma_m(z));
        assert!(
            (ratio - 1.0).abs() < 0.15,
            "z = {z} m: measured {measured} m, model {expected} m"
        );
        // The published σ_z alone (Nguyen et al.) would be off by the quantisation term.
        assert!(model.axial_sigma_m(z) < expected);
    }
    // Spot values of the model: σ_z(2 m) = 0.0012 + 0.0019·1.6² m; Δz(2 m) = 4/(8·575.8·0.075) m.
    assert!((model.axial_sigma_m(2.0) - 0.006064).abs() < 1e-9);
    assert!((model.quantisation_step_m(2.0) - 4.0 / 345.48).abs() < 1e-9);
}

#[test]
fn same_seed_gives_the_same_frame_bytes_and_another_seed_does_not() {
    let kinect = KinectConfig {
        edge_dropouts: true,
        ..KinectConfig::default()
    };
    let mut scene = wall_scene(2.0);
    scene.spheres.push(SphereConfig {
        name: "prop".into(),
        center_m: [0.0, 0.0, 1.5],
        radius_m: 0.2,
    });
    let clean = ideal(&scene, &kinect);
    let run = |cfg: &KinectConfig, index: u64| {
        let mut frame = clean.clone();
        KinectNoise::new(cfg)
            .unwrap()
            .apply(&mut frame, index)
            .unwrap();
        let mut mm = Vec::new();
        frame.write_mm_u16(&mut mm);
        mm
    };
    let a = run(&kinect, 7);
    assert_eq!(a, run(&kinect, 7));
    assert_ne!(a, run(&kinect, 8));
    let other = KinectConfig {
        seed: kinect.seed + 1,
        ..kinect.clone()
    };
    assert_ne!(a, run(&other, 7));
    // Independent of the rayon thread count.
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    assert_eq!(a, single.install(|| run(&kinect, 7)));
}

#[test]
fn noise_switch_off_leaves_exact_depth_and_range_still_clips() {
    let kinect = KinectConfig {
        noise: false,
        ..KinectConfig::default()
    };
    let mut model = KinectNoise::new(&kinect).unwrap();
    let mut frame = ideal(&wall_scene(1.234), &kinect);
    model.apply(&mut frame, 3).unwrap();
    assert!(frame.depth_m().iter().all(|&d| d == 1.234_f32));
    for (z, valid) in [(0.45, false), (4.2, false), (3.9, true)] {
        for noise in [false, true] {
            let cfg = KinectConfig {
                noise,
                ..KinectConfig::default()
            };
            let mut frame = ideal(&wall_scene(z), &cfg);
            KinectNoise::new(&cfg)
                .unwrap()
                .apply(&mut frame, 0)
                .unwrap();
            let valid_count = frame.depth_m().iter().filter(|&&d| d > 0.0).count();
            if valid {
                assert!(valid_count > 300_000, "z = {z}, noise = {noise}");
            } else {
                assert_eq!(valid_count, 0, "z = {z}, noise = {noise}");
            }
        }
    }
}

#[test]
fn edge_dropouts_hit_only_pixels_at_depth_discontinuities() {
    let kinect = KinectConfig {
        edge_dropouts: true,
        edge_dropout_probability: 1.0,
        ..KinectConfig::default()
    };
    let mut scene = wall_scene(3.0);
    scene.spheres.push(SphereConfig {
        name: "prop".into(),
        center_m: [0.0, 0.0, 1.5],
        radius_m: 0.2,
    });
    let clean = ideal(&scene, &kinect);
    let mut frame = clean.clone();
    KinectNoise::new(&kinect)
        .unwrap()
        .apply(&mut frame, 0)
        .unwrap();
    let (w, h) = (640_usize, 480_usize);
    let c = clean.depth_m();
    let mut edges = 0;
    for v in 0..h {
        for u in 0..w {
            let z = c[v * w + u];
            let neighbours = [
                (u.wrapping_sub(1), v),
                (u + 1, v),
                (u, v.wrapping_sub(1)),
                (u, v + 1),
            ];
            let edge = neighbours
                .iter()
                .filter(|(uu, vv)| *uu < w && *vv < h)
                .any(|(uu, vv)| (c[vv * w + uu] - z).abs() > 0.1);
            let out = frame.depth_m()[v * w + u];
            if edge {
                edges += 1;
                assert_eq!(out, 0.0, "edge pixel ({u}, {v}) dropped");
            } else {
                assert!(out > 0.0, "interior pixel ({u}, {v}) kept");
            }
        }
    }
    // The sphere's outline: about 2·2π·R pixels (both sides of the discontinuity).
    assert!(edges > 500, "{edges}");
}

/// The fused noise + millimetre pass equals the model followed by the frame's own
/// quantisation, bit for bit, with and without dropouts and with the noise off.
#[test]
fn fused_millimetre_pass_equals_model_then_quantisation() {
    let mut scene = wall_scene(2.5);
    scene.spheres.push(SphereConfig {
        name: "prop".into(),
        center_m: [0.1, 0.0, 1.2],
        radius_m: 0.3,
    });
    for (noise, edge_dropouts) in [(true, false), (true, true), (false, false)] {
        let kinect = KinectConfig {
            noise,
            edge_dropouts,
            ..KinectConfig::default()
        };
        let clean = ideal(&scene, &kinect);
        let mut model = KinectNoise::new(&kinect).unwrap();
        let (mut two_step, mut fused) = (clean.clone(), clean.clone());
        let (mut mm_two, mut mm_fused) = (Vec::new(), vec![9u16; 3]);
        model.apply(&mut two_step, 11).unwrap();
        two_step.quantise_mm(&mut mm_two);
        model
            .apply_quantised_mm(&mut fused, 11, &mut mm_fused)
            .unwrap();
        assert_eq!(mm_fused, mm_two, "noise {noise}, dropouts {edge_dropouts}");
        let bits = |f: &DepthFrame| f.depth_m().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fused), bits(&two_step));
    }
}

/// The vectorised row path (no dropouts) gives bit for bit the per-pixel scalar model (the
/// dropout path with probability 0), on a scene from below the near range to past the
/// table of disparity steps, with invalid pixels mixed in.
#[test]
fn vectorised_rows_equal_the_per_pixel_model() {
    let mut scene = wall_scene(6.0);
    for (i, z) in [0.3, 0.5, 0.8, 1.5, 2.5, 4.0].iter().enumerate() {
        scene.spheres.push(SphereConfig {
            name: format!("s{i}"),
            center_m: [-1.0 + 0.4 * i as f64, 0.0, *z],
            radius_m: 0.15,
        });
    }
    let fast_cfg = KinectConfig {
        edge_dropouts: false,
        max_range_m: 8.0,
        ..KinectConfig::default()
    };
    let scalar_cfg = KinectConfig {
        edge_dropouts: true,
        edge_dropout_probability: 0.0,
        ..fast_cfg.clone()
    };
    let mut clean = ideal(&scene, &fast_cfg);
    for (i, d) in clean.depth_m_mut().iter_mut().enumerate() {
        if i % 97 == 0 {
            *d = 0.0;
        }
    }
    for index in [0, 5, 123] {
        let (mut fast, mut scalar) = (clean.clone(), clean.clone());
        KinectNoise::new(&fast_cfg)
            .unwrap()
            .apply(&mut fast, index)
            .unwrap();
        KinectNoise::new(&scalar_cfg)
            .unwrap()
            .apply(&mut scalar, index)
            .unwrap();
        let bits = |f: &DepthFrame| f.depth_m().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&scalar), "frame {index}");
        assert!(fast.depth_m().iter().filter(|d| **d > 0.0).count() > 100_000);
    }
}
