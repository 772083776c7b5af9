//! `ca-daemon distance --depth FRAME.png --query QUERY.json [--repeat N]`: runs the
//! depth-space distance kernel (ca-depth, SPEC §3) on one depth image and prints JSON.
//!
//! QUERY.json:
//! `{"camera": {"width", "height", "fx", "fy", "cx", "cy"}, "rho_m", "alpha", "v_max_m_s",
//!   "points": [{"name", "center_in_camera_m": [x, y, z], "radius_m"}]}` (camera frame,
//! metres). Output: `{"points": [{"name", "min_distance_m" (null if no pixel within ρ),
//! "closest_point_in_camera_m", "repulsive_in_camera_m_s", "pixels_in_range"}],
//! "kernel_time_us"}` where `kernel_time_us` is the median over `--repeat` runs of the kernel
//! alone (no file loading).
//!
//! With several `--depth` frames the query describes several cameras (issue 17; see
//! [`crate::distance_multi`]).

use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use ca_depth::{
    Camera, CameraIntrinsics, ControlSphere, DepthError, DepthFrame, DistanceKernel, PointDistance,
    RepulsionParams,
};
use serde::{Deserialize, Serialize};

use crate::cli;

/// The query file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Query {
    camera: CameraIntrinsics,
    rho_m: f32,
    alpha: f32,
    v_max_m_s: f32,
    points: Vec<QueryPoint>,
}

/// One control sphere of the query, camera frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct QueryPoint {
    name: String,
    center_in_camera_m: [f32; 3],
    radius_m: f32,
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
    closest_point_in_camera_m: [f32; 3],
    repulsive_in_camera_m_s: [f32; 3],
    pixels_in_range: u32,
}

fn load_query(path: &Path) -> anyhow::Result<Query> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read query {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("malformed query JSON in {}", path.display()))
}

/// Runs the subcommand.
pub fn run(args: &cli::DistanceArgs) -> anyhow::Result<ExitCode> {
    if args.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    let depth = match args.depth.as_slice() {
        [one] => one,
        several => return crate::distance_multi::run(several, &args.query, args.repeat),
    };
    let query = load_query(&args.query)?;
    let camera = Camera::new(query.camera)
        .with_context(|| format!("query {}: camera", args.query.display()))?;
    // The size is checked against the camera from the PNG header, before decoding.
    let frame = DepthFrame::load_png_mm_sized(depth, camera.width(), camera.height())
        .with_context(|| format!("cannot load depth frame {}", depth.display()))?;
    let params = RepulsionParams {
        rho_m: query.rho_m,
        alpha: query.alpha,
        v_max_m_s: query.v_max_m_s,
    };
    let spheres: Vec<ControlSphere> = query
        .points
        .iter()
        .map(|p| ControlSphere {
            center_in_camera_m: p.center_in_camera_m,
            radius_m: p.radius_m,
        })
        .collect();
    let mut kernel = DistanceKernel::new(&camera, params, spheres.len())
        .with_context(|| format!("query {}", args.query.display()))?;
    let mut out = vec![PointDistance::default(); spheres.len()];
    let mut times_us = Vec::with_capacity(args.repeat as usize);
    for _ in 0..args.repeat {
        let start = Instant::now();
        let result = kernel.compute(&frame, &spheres, &mut out);
        times_us.push(start.elapsed().as_secs_f64() * 1e6);
        result.map_err(|e| name_point_error(e, &query.points))?;
    }
    let median_us = median(&mut times_us);
    let output = Output {
        points: query
            .points
            .iter()
            .zip(&out)
            .map(|(p, d)| OutputPoint {
                name: &p.name,
                min_distance_m: d.min_distance_m,
                closest_point_in_camera_m: d.closest_point_in_camera_m,
                repulsive_in_camera_m_s: d.repulsive_in_camera_m_s,
                pixels_in_range: d.pixels_in_range,
            })
            .collect(),
        kernel_time_us: median_us,
    };
    println!("{}", serde_json::to_string_pretty(&output)?);
    Ok(ExitCode::SUCCESS)
}

/// The median of `times` (sorted in place; not empty).
pub(crate) fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let n = times.len();
    if n % 2 == 1 {
        times[n / 2]
    } else {
        0.5 * (times[n / 2 - 1] + times[n / 2])
    }
}

/// Adds the point's name to a per-point kernel error.
fn name_point_error(err: DepthError, points: &[QueryPoint]) -> anyhow::Error {
    let index = match &err {
        DepthError::PointBehindCamera { index, .. } | DepthError::InvalidPoint { index, .. } => {
            Some(*index)
        }
        _ => None,
    };
    match index.and_then(|i| points.get(i)) {
        Some(p) => anyhow::Error::new(err).context(format!("query point \"{}\"", p.name)),
        None => anyhow::Error::new(err),
    }
}
