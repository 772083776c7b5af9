//! `ca-daemon distance --depth A.png --depth B.png … --query QUERY.json [--repeat N]`: the
//! multi-camera kernel (issue 17's clearing rule, `ca_depth::MultiCameraKernel`) on one
//! depth image per camera; every frame is taken as fresh (it clears).
//!
//! QUERY.json: `{"cameras": [{"fx", "fy", "cx", "cy", "width", "height",
//! "world_from_camera": 4×4 row-major, metres (as in render's --info-json)}, …]` (in the order
//! of the `--depth` frames), `"points": [{"name" (optional), "center_in_world_m": [x, y, z],
//! "radius_m"}]`, `"rho_m"`, `"alpha"`, `"v_max_m_s"`, `"free_space_margin_m"`}, and optionally
//! `"robot_q_rad"` (7 joint positions, rad; default none), `"urdf"` (default
//! `models/lwr4.urdf`) and `"self_filter_margin_m"` (default 0.04, the lab's); per camera
//! optionally `"depth_noise"`: `{"sigma_const_m", "sigma_quad_per_m", "sigma_offset_m",
//! "disparity_scale_m"}` (as in render's --info-json; default none), with the query's
//! `"noise_margin_sigmas"` (default 6, the lab's). Output:
//! `{"points": [{"name", "min_distance_m" (null if nothing within ρ), "closest_point_in_world_m",
//! "repulsive_in_world_m_s", "pixels_in_range"}], "kernel_time_us"}` (world frame).
//!
//! A PNG frame cannot mark a pixel as removed by the self-filter, so without `robot_q_rad`
//! every pixel is an obstacle reading and the clearing rule's amendment (an assumed point
//! inside the control point's sphere inflated by `self_filter_margin_m`, where another
//! camera's self-filter removed the pixel, is cleared) never fires. With `robot_q_rad` each
//! frame is first self-filtered with the arm of `urdf` at that pose, inflated by
//! `self_filter_margin_m`, as a session's perception does (the support filter is not run):
//! then the result is the session's rule. A camera with a `depth_noise` model has its
//! self-filter's margin widened to that sensor's noise bound at `noise_margin_sigmas`
//! standard deviations where the bound is larger (`ca_depth::DepthNoise`), as a session does
//! for each camera: without it a far camera's own arm pixels, read up to Δz/2 + kσ_z in
//! front of the arm, count as obstacles. `kernel_time_us` excludes the self-filter.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use ca_depth::{
    Camera, CameraInput, CameraIntrinsics, CameraRig, DepthFrame, DepthNoise, MultiCameraKernel,
    MultiPointDistance, RepulsionParams, SelfFilter, WorldSphere,
};
use ca_kin::{Chain, LinkPoses};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Query {
    cameras: Vec<QueryCamera>,
    points: Vec<QueryPoint>,
    rho_m: f32,
    alpha: f32,
    v_max_m_s: f32,
    free_space_margin_m: f64,
    /// The amendment's margin (the self-filter's inflation of the robot); default the lab's.
    #[serde(default = "default_self_filter_margin_m")]
    self_filter_margin_m: f64,
    /// Self-filter the frames with the arm at these joint positions, rad.
    #[serde(default)]
    robot_q_rad: Option<[f64; 7]>,
    /// The arm's URDF for `robot_q_rad`.
    #[serde(default = "default_urdf")]
    urdf: PathBuf,
    /// Standard deviations of the cameras' `depth_noise` the self-filter tolerates.
    #[serde(default = "default_noise_margin_sigmas")]
    noise_margin_sigmas: f64,
}

fn default_noise_margin_sigmas() -> f64 {
    ca_control::PerceptionConfig::default().noise_margin_sigmas
}

fn default_urdf() -> PathBuf {
    PathBuf::from("models/lwr4.urdf")
}

fn default_self_filter_margin_m() -> f64 {
    ca_control::PerceptionConfig::default().self_filter_margin_m
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryCamera {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: u32,
    height: u32,
    world_from_camera: [[f64; 4]; 4],
    /// The sensor's noise model (render's --info-json), for the self-filter's tolerance.
    #[serde(default)]
    depth_noise: Option<QueryNoise>,
}

/// `ca_depth::DepthNoise` as the query spells it.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryNoise {
    sigma_const_m: f64,
    sigma_quad_per_m: f64,
    sigma_offset_m: f64,
    disparity_scale_m: f64,
}

impl From<QueryNoise> for DepthNoise {
    fn from(n: QueryNoise) -> DepthNoise {
        DepthNoise {
            sigma_const_m: n.sigma_const_m,
            sigma_quad_per_m: n.sigma_quad_per_m,
            sigma_offset_m: n.sigma_offset_m,
            disparity_scale_m: n.disparity_scale_m,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryPoint {
    #[serde(default)]
    name: String,
    center_in_world_m: [f64; 3],
    radius_m: f64,
}

#[derive(Debug, Serialize)]
struct Output<'a> {
    points: Vec<OutputPoint<'a>>,
    kernel_time_us: f64,
}

#[derive(Debug, Serialize)]
struct OutputPoint<'a> {
    name: &'a str,
    min_distance_m: Option<f32>,
    closest_point_in_world_m: [f64; 3],
    repulsive_in_world_m_s: [f64; 3],
    pixels_in_range: u32,
}

/// A rigid transform from a 4×4 row-major matrix; an error unless its rotation part is a
/// rotation (orthonormal, det +1, within 10⁻⁶) and the last row is (0, 0, 0, 1).
fn rigid(rows: &[[f64; 4]; 4], index: usize) -> Result<Isometry3<f64>> {
    let m = Matrix4::from_fn(|r, c| rows[r][c]);
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormal = (r.transpose() * r - Matrix3::identity()).norm() < 1e-6;
    let last = (m.row(3) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm() < 1e-9;
    if !(m.iter().all(|v| v.is_finite()) && orthonormal && r.determinant() > 0.0 && last) {
        bail!("query cameras[{index}].world_from_camera is not a rigid transform");
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rotation,
    ))
}

/// Replaces every frame by its self-filtered frame, the arm of `query.urdf` at `q` inflated
/// by `query.self_filter_margin_m` (widened to the camera's `depth_noise`, if given), in each
/// camera's frame.
fn self_filter(
    query: &Query,
    q: &[f64; 7],
    cameras: &[Camera],
    poses: &[Isometry3<f64>],
    frames: &mut [DepthFrame],
) -> Result<()> {
    if q.iter().any(|v| !v.is_finite()) {
        bail!("query robot_q_rad must be finite");
    }
    let chain = Chain::from_urdf_path(&query.urdf)
        .with_context(|| format!("query urdf {}", query.urdf.display()))?;
    let mut links = LinkPoses::new(&chain);
    chain.forward(q, &mut links);
    let mut prims = chain.primitive_buffer();
    let views = cameras.iter().zip(poses).zip(frames.iter_mut());
    for (i, ((camera, pose), frame)) in views.enumerate() {
        let n = chain.collision_primitives(&links, &pose.inverse(), &mut prims);
        let mut filter = SelfFilter::new(camera, query.self_filter_margin_m)
            .context("query self_filter_margin_m")?;
        if let Some(noise) = query.cameras.get(i).and_then(|c| c.depth_noise) {
            filter
                .set_noise_tolerance(&noise.into(), query.noise_margin_sigmas)
                .with_context(|| {
                    format!("query cameras[{i}].depth_noise or noise_margin_sigmas")
                })?;
        }
        let mut filtered = DepthFrame::new(camera.width(), camera.height());
        let mut mask = vec![0u8; camera.width() as usize * camera.height() as usize];
        filter.apply(frame, &prims[..n], &mut filtered, &mut mask)?;
        *frame = filtered;
    }
    Ok(())
}

/// Runs the several-camera form of the subcommand.
pub fn run(depth: &[PathBuf], query_path: &Path, repeat: u32) -> Result<ExitCode> {
    let text = std::fs::read_to_string(query_path)
        .with_context(|| format!("cannot read query {}", query_path.display()))?;
    let query: Query = serde_json::from_str(&text).with_context(|| {
        format!(
            "malformed several-camera query JSON in {}",
            query_path.display()
        )
    })?;
    if query.cameras.len() != depth.len() {
        bail!(
            "{} --depth frames but the query has {} cameras",
            depth.len(),
            query.cameras.len()
        );
    }
    let mut cameras = Vec::with_capacity(depth.len());
    let mut poses = Vec::with_capacity(depth.len());
    let mut frames = Vec::with_capacity(depth.len());
    for (i, (c, path)) in query.cameras.iter().zip(depth).enumerate() {
        let camera = Camera::new(CameraIntrinsics {
            width: c.width,
            height: c.height,
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
        })
        .with_context(|| format!("query cameras[{i}]"))?;
        frames.push(
            DepthFrame::load_png_mm_sized(path, camera.width(), camera.height())
                .with_context(|| format!("cannot load depth frame {}", path.display()))?,
        );
        poses.push(rigid(&c.world_from_camera, i)?);
        cameras.push(camera);
    }
    if let Some(q) = &query.robot_q_rad {
        self_filter(&query, q, &cameras, &poses, &mut frames)?;
    }
    let params = RepulsionParams {
        rho_m: query.rho_m,
        alpha: query.alpha,
        v_max_m_s: query.v_max_m_s,
    };
    let rig = CameraRig::new(&cameras, &poses);
    let n = query.points.len();
    let mut kernel = MultiCameraKernel::new(
        rig,
        params,
        query.free_space_margin_m,
        query.self_filter_margin_m,
        n,
    )
    .with_context(|| format!("query {}", query_path.display()))?;
    let spheres: Vec<WorldSphere> = query
        .points
        .iter()
        .map(|p| WorldSphere {
            center_in_world_m: p.center_in_world_m,
            radius_m: p.radius_m,
        })
        .collect();
    let inputs: Vec<CameraInput> = frames
        .iter()
        .map(|frame| CameraInput {
            frame,
            clears: true,
        })
        .collect();
    let mut out = vec![MultiPointDistance::default(); n];
    let mut times_us = Vec::with_capacity(repeat as usize);
    for _ in 0..repeat {
        let start = Instant::now();
        let result = kernel.compute(&inputs, &spheres, &mut out);
        times_us.push(start.elapsed().as_secs_f64() * 1e6);
        result.with_context(|| format!("query {}", query_path.display()))?;
    }
    let output = Output {
        points: query
            .points
            .iter()
            .zip(&out)
            .map(|(p, d)| OutputPoint {
                name: &p.name,
                min_distance_m: d.min_distance_m,
                closest_point_in_world_m: d.closest_point_in_world_m,
                repulsive_in_world_m_s: d.repulsive_in_world_m_s,
                pixels_in_range: d.pixels_in_range,
            })
            .collect(),
        kernel_time_us: crate::distance_cmd::median(&mut times_us),
    };
    println!("{}", serde_json::to_string_pretty(&output)?);
    Ok(ExitCode::SUCCESS)
}
