//! Simulated Kinect: one VGA frame of the lab scene (config defaults = config/lab.toml) with
//! the human's hand at the arm's tool (t = 8 s of the pursuit), the arm at its start pose
//! rendered from its URDF collision primitives. Beside it in the same run: the brute-force
//! baseline (every pixel against every solid, no bounding-box rasterisation), the Kinect noise
//! model alone, and a whole sensor frame (render + noise). Target: well under the 33.3 ms
//! frame period of the 30 Hz camera.

use std::hint::black_box;
use std::path::PathBuf;

use ca_depth::{Camera, DepthFrame, Primitive};
use ca_kin::{Chain, LinkPoses};
use ca_sim::{
    BallConfig, DepthRenderer, HumanConfig, KinectConfig, KinectNoise, SceneConfig, SceneShape,
    World,
};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{Isometry3, Point3};

/// Start pose of config/lab.toml, rad.
const START_Q_RAD: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];

struct Lab {
    kinect: KinectConfig,
    camera: Camera,
    world_from_camera: Isometry3<f64>,
    world: World,
    robot: Vec<Primitive>,
}

fn lab() -> Option<Lab> {
    let chain =
        Chain::from_urdf_path(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/lwr4.urdf"))
            .ok()?;
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&START_Q_RAD, &mut poses);
    let mut robot = chain.primitive_buffer();
    chain.collision_primitives(&poses, &Isometry3::identity(), &mut robot);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    let kinect = KinectConfig::default();
    let mut world = World::new(
        &SceneConfig::default(),
        &HumanConfig::default(),
        &BallConfig::default(),
    )
    .ok()?;
    world.step(8_000_000_000, &tool);
    let hand = world.hand_in_world()?;
    eprintln!("hand {:.3} m from the tool point", (hand - tool).norm());
    Some(Lab {
        camera: Camera::new(kinect.intrinsics()).ok()?,
        world_from_camera: kinect.world_from_camera().ok()?,
        kinect,
        world,
        robot,
    })
}

/// Every pixel against every solid: what the bounding-box rasteriser saves.
fn brute_force(lab: &Lab, shapes: &[SceneShape], out: &mut [f32]) {
    let k = lab.camera.intrinsics();
    for v in 0..k.height {
        let yf = (f64::from(v) - k.cy) / k.fy;
        for u in 0..k.width {
            let xf = (f64::from(u) - k.cx) / k.fx;
            let best = shapes
                .iter()
                .filter_map(|s| s.ray_hit_depth(xf, yf))
                .fold(f64::INFINITY, f64::min);
            out[(v * k.width + u) as usize] = if best.is_finite() { best as f32 } else { 0.0 };
        }
    }
}

fn render(c: &mut Criterion) {
    let Some(lab) = lab() else {
        eprintln!("lab scene does not build; nothing to bench");
        return;
    };
    let mut renderer = DepthRenderer::new(&lab.camera, &lab.world_from_camera);
    let Ok(mut noise) = KinectNoise::new(&lab.kinect) else {
        return;
    };
    let mut frame = DepthFrame::new(lab.kinect.width, lab.kinect.height);
    let camera_from_world = lab.world_from_camera.inverse();
    let shapes: Vec<SceneShape> = lab
        .world
        .static_shapes()
        .iter()
        .map(|s| s.shape.transformed(&camera_from_world))
        .chain(
            lab.world
                .obstacles()
                .iter()
                .chain(&lab.robot)
                .map(|p| SceneShape::Primitive(p.transformed(&camera_from_world))),
        )
        .collect();
    let mut reference = vec![0.0_f32; (lab.kinect.width * lab.kinect.height) as usize];
    eprintln!(
        "{} solids ({} robot primitives)",
        shapes.len(),
        lab.robot.len()
    );

    let mut group = c.benchmark_group("render_lab_vga");
    group.throughput(Throughput::Elements(u64::from(
        lab.kinect.width * lab.kinect.height,
    )));
    group.bench_function("windowed_rayon", |b| {
        b.iter(|| renderer.render(black_box(&lab.world), black_box(&lab.robot), &mut frame))
    });
    group.bench_function("brute_force_1_thread_baseline", |b| {
        b.iter(|| brute_force(black_box(&lab), black_box(&shapes), &mut reference))
    });
    let _ = renderer.render(&lab.world, &lab.robot, &mut frame);
    let clean = frame.clone();
    let mut index = 0_u64;
    group.bench_function("kinect_noise", |b| {
        b.iter(|| {
            frame.copy_from(&clean);
            index += 1;
            noise.apply(&mut frame, black_box(index))
        })
    });
    group.bench_function("sensor_frame_render_plus_noise", |b| {
        b.iter(|| {
            index += 1;
            let _ = renderer.render(&lab.world, &lab.robot, &mut frame);
            noise.apply(&mut frame, black_box(index))
        })
    });
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
