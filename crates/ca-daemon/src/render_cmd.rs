//! `ca-daemon render CONFIG --time-s T --out FRAME.png [--camera N] [--no-noise] [--info-json INFO.json]`:
//! the simulated Kinect frame of a session config at scene time T, with the robot held at its
//! configured start pose (the human's pursuit aims at that pose's tool point). Writes a 16-bit
//! PNG in millimetres (0 = invalid) and optionally the camera's intrinsics,
//! `world_from_camera` (4×4, row-major, metres) and noise model (`depth_noise`, as
//! `distance`'s several-camera query takes it) as JSON; prints one JSON line on stdout.
//!
//! `--camera N` renders camera N of the config (0 = `[camera]`, default; N ≥ 1 the Nth
//! `[[extra_cameras]]` entry), with that camera's intrinsics, pose, rate and seed.
//!
//! The noise stream is frame k = floor(T · rate_hz) of the session, so a render at T gives
//! the same bytes as the session's frame captured at that time.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use ca_depth::{Camera, DepthFrame, Primitive};
use ca_kin::{Chain, LinkPoses};
use ca_sim::{DepthRenderer, KinectConfig, KinectNoise, World};
use nalgebra::{Isometry3, Point3};

use crate::cli;

/// The robot's collision primitives (world frame) and tool point at `q`.
fn robot_at(urdf: &Path, q: &[f64; 7]) -> Result<(Vec<Primitive>, Point3<f64>)> {
    let chain =
        Chain::from_urdf_path(urdf).with_context(|| format!("robot.urdf {}", urdf.display()))?;
    if q.iter().any(|v| !v.is_finite()) {
        bail!("robot.start_q_rad must be finite");
    }
    let mut poses = LinkPoses::new(&chain);
    chain.forward(q, &mut poses);
    let mut prims = chain.primitive_buffer();
    let written = chain.collision_primitives(&poses, &Isometry3::identity(), &mut prims);
    prims.truncate(written);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    Ok((prims, tool))
}

/// Runs the subcommand.
pub fn run(args: &cli::RenderArgs) -> Result<ExitCode> {
    if !(args.time_s.is_finite() && args.time_s >= 0.0) {
        bail!("--time-s must be a finite time >= 0, got {}", args.time_s);
    }
    let mut cfg = crate::config::load(&args.config, &[])?;
    if args.camera > 0 {
        let Some(extra) = cfg.extra_cameras.get(args.camera - 1) else {
            bail!(
                "--camera {}: the config has {} camera(s) (0 = [camera], 1.. = [[extra_cameras]])",
                args.camera,
                cfg.extra_cameras.len() + 1
            );
        };
        cfg.camera = extra.clone();
    }
    if args.no_noise {
        cfg.camera.noise = false;
    }
    cfg.camera.validate()?;
    let (robot, tool) = robot_at(&cfg.robot.urdf, &cfg.robot.start_q_rad)?;
    let mut world = World::new(&cfg.scene, &cfg.human, &cfg.ball)?;
    let t_ns = (args.time_s * 1e9).round() as u64;
    world.step(t_ns, &tool);

    let world_from_camera = cfg.camera.world_from_camera()?;
    let camera = Camera::new(cfg.camera.intrinsics())?;
    let mut renderer = DepthRenderer::new(&camera, &world_from_camera);
    let mut noise = KinectNoise::new(&cfg.camera)?;
    let mut frame = DepthFrame::new(camera.width(), camera.height());
    renderer.render(&world, &robot, &mut frame)?;
    let frame_index = (args.time_s * cfg.camera.rate_hz).floor() as u64;
    noise.apply(&mut frame, frame_index)?;
    frame
        .save_png_mm(&args.out)
        .with_context(|| format!("cannot write {}", args.out.display()))?;

    if let Some(path) = &args.info_json {
        let info = info_json(&cfg.camera, &world_from_camera, args.time_s, frame_index);
        let text = serde_json::to_string_pretty(&info)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let valid = frame.depth_m().iter().filter(|&&d| d > 0.0).count();
    let summary = serde_json::json!({
        "out": args.out.display().to_string(),
        "time_s": args.time_s,
        "frame_index": frame_index,
        "noise": cfg.camera.noise,
        "width": camera.width(),
        "height": camera.height(),
        "valid_pixels": valid,
    });
    println!("{summary}");
    Ok(ExitCode::SUCCESS)
}

/// INFO.json: intrinsics, `world_from_camera` as 4×4 row-major rows (metres; REP 103
/// optical frame: +x right, +y down, +z forward), the scene time and frame index.
fn info_json(
    camera: &KinectConfig,
    world_from_camera: &Isometry3<f64>,
    time_s: f64,
    frame_index: u64,
) -> serde_json::Value {
    let m = world_from_camera.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| m[(r, c)]).collect())
        .collect();
    serde_json::json!({
        "width": camera.width,
        "height": camera.height,
        "fx": camera.fx,
        "fy": camera.fy,
        "cx": camera.cx,
        "cy": camera.cy,
        "depth_unit": "mm, planar z, 0 = invalid",
        "world_from_camera": rows,
        "time_s": time_s,
        "frame_index": frame_index,
        "noise": camera.noise,
        // The noise model as `distance`'s query takes it (null with the noise off).
        "depth_noise": crate::session::depth_noise(camera).map(|n| serde_json::json!({
            "sigma_const_m": n.sigma_const_m,
            "sigma_quad_per_m": n.sigma_quad_per_m,
            "sigma_offset_m": n.sigma_offset_m,
            "disparity_scale_m": n.disparity_scale_m,
        })),
    })
}
