//! `closest.png`: the depth frame of the closest perceived approach, colour-mapped, with the
//! self-filter mask tinted, the control spheres (projected circles), the repulsive arrows
//! and the closest obstacle points drawn on it.
//!
//! World points go into the image with `world_from_camera` (config) and the recorded
//! intrinsics: u = fx·x/z + cx, v = fy·y/z + cy (SPEC §3); a sphere of radius r at depth z
//! is drawn as a circle of fx·r/z pixels. Sphere centres: FK of the measured joint state
//! nearest the frame's capture time.

use std::path::Path;

use anyhow::Result;
use ca_kin::LinkPoses;
use nalgebra::{Isometry3, Point3, Vector3};
use plotters::prelude::*;

use super::data::{SessionData, Snapshot};
use super::overlay::{arrow, clip, shaft, side_panel, Canvas};
use super::plots::{pe, FONT};
use super::setup::Setup;

/// Output pixels per depth pixel.
const SCALE: f64 = 1.5;
/// Arrow length per m/s of repulsive speed, m (as the `/ca/markers` arrows).
const ARROW_M_PER_M_S: f64 = 0.5;
pub(super) const TITLE_H: i32 = 56;
const SIDE_W: i32 = 330;
pub(super) const ROBOT_TINT: RGBColor = RGBColor(255, 0, 200);
pub(super) const SUPPORT_TINT: RGBColor = RGBColor(150, 150, 150);
pub(super) const ARROW: RGBColor = RGBColor(255, 40, 40);
/// Depth colour map anchors, near → far (viridis, reversed: near is bright).
const RAMP: [(f64, f64, f64); 5] = [
    (253.0, 231.0, 37.0),
    (94.0, 201.0, 98.0),
    (33.0, 145.0, 140.0),
    (59.0, 82.0, 139.0),
    (68.0, 1.0, 84.0),
];

/// The camera model used to project world points.
struct Projector {
    camera_from_world: Isometry3<f64>,
    world_from_camera: Isometry3<f64>,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

impl Projector {
    /// World height z (m) of depth pixel (u, v) at planar depth `depth_m`.
    fn world_z(&self, u: f64, v: f64, depth_m: f64) -> f64 {
        let p = Point3::new(
            (u - self.cx) * depth_m / self.fx,
            (v - self.cy) * depth_m / self.fy,
            depth_m,
        );
        (self.world_from_camera * p).z
    }

    /// (u, v) in output pixels and depth, m; None behind the camera.
    fn project(&self, p_in_world: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let p = self.camera_from_world * p_in_world;
        (p.z > 1e-3).then(|| {
            (
                SCALE * (self.fx * p.x / p.z + self.cx),
                TITLE_H as f64 + SCALE * (self.fy * p.y / p.z + self.cy),
                p.z,
            )
        })
    }
}

pub(super) fn ramp(x: f64) -> RGBColor {
    let x = x.clamp(0.0, 1.0) * (RAMP.len() - 1) as f64;
    let i = (x.floor() as usize).min(RAMP.len() - 2);
    let f = x - i as f64;
    let (a, b) = (RAMP[i], RAMP[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// (near, far) for the colour map: 2nd and 98th percentile of the valid depths, m.
fn depth_span(depth_m: &[f32]) -> (f64, f64) {
    let mut valid: Vec<f32> = depth_m
        .iter()
        .step_by(7)
        .copied()
        .filter(|d| *d > 0.0)
        .collect();
    if valid.is_empty() {
        return (0.5, 4.0);
    }
    valid.sort_by(f32::total_cmp);
    let at = |q: f64| f64::from(valid[((valid.len() - 1) as f64 * q) as usize]);
    let (near, far) = (at(0.02), at(0.98));
    (near, far.max(near + 0.1))
}

/// Draws the picture; returns the line for summary.md.
pub fn draw(path: &Path, data: &SessionData, setup: &Setup) -> Result<String> {
    let Some(shot) = &data.closest else {
        anyhow::bail!("no depth frame to draw");
    };
    let (w, h) = (shot.depth.width, shot.depth.height);
    let (img_w, img_h) = ((f64::from(w) * SCALE) as i32, (f64::from(h) * SCALE) as i32);
    let size = ((img_w + SIDE_W) as u32, (img_h + TITLE_H + 10) as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (near, far) = depth_span(&shot.depth.depth_m);
    let projector = projector(data, setup, shot)?;
    let support_z_m = setup.config.support_plane_z_m;
    let labels = mask_labels(shot, &projector, support_z_m);
    draw_depth(&root, shot, &labels, (img_w, img_h), (near, far))?;
    let mut notes = Vec::new();
    let drawn = overlay(&root, data, setup, shot, &projector, &mut notes)?;
    side_panel(&root, img_w, (near, far), &labels)?;
    let title = match shot.min_distance_m {
        Some(d) => format!(
            "Depth frame at the closest approach: t = {:.2} s, min perceived distance {d:.3} m",
            shot.t_s
        ),
        None => format!(
            "No obstacle within ρ in any frame: last frame, t = {:.2} s",
            shot.t_s
        ),
    };
    root.draw_text(&title, &(FONT, 26).into_font().color(&BLACK), (12, 14))
        .map_err(pe)?;
    root.present().map_err(pe)?;
    let mut line = format!(
        "`closest.png`: depth frame at t = {:.2} s colour-mapped ({near:.2}–{far:.2} m), \
         self-filter mask tinted magenta{}, {drawn} control spheres and their repulsive arrows \
         ({ARROW_M_PER_M_S} m per m/s).",
        shot.t_s,
        if shot.mask.is_some() {
            ""
        } else {
            " (no mask recorded)"
        },
    );
    for n in notes {
        line.push(' ');
        line.push_str(&n);
    }
    Ok(line)
}

/// Per depth pixel: 0 other, 1 robot, 2 support surface (table/floor plane).
///
/// The recorded mask marks every pixel perception removed (the daemon's self-filter and its
/// support-plane filter alike); a masked pixel whose world height is at or below the
/// support plane (+1 cm) is taken as support, the rest as robot.
pub(super) struct Labels {
    pub label: Vec<u8>,
    pub robot: usize,
    pub support: usize,
}

fn mask_labels(shot: &Snapshot, projector: &Projector, support_z_m: Option<f64>) -> Labels {
    let (w, h) = (shot.depth.width as usize, shot.depth.height as usize);
    let mut out = Labels {
        label: vec![0; w * h],
        robot: 0,
        support: 0,
    };
    let Some(mask) = shot
        .mask
        .as_ref()
        .filter(|m| m.width as usize == w && m.height as usize == h)
    else {
        return out;
    };
    for (i, (&m, &d)) in mask.data.iter().zip(&shot.depth.depth_m).enumerate() {
        if m == 0 {
            continue;
        }
        let (u, v) = ((i % w) as f64, (i / w) as f64);
        let low = support_z_m
            .is_some_and(|z| d > 0.0 && projector.world_z(u, v, f64::from(d)) <= z + 0.01);
        if low {
            out.label[i] = 2;
            out.support += 1;
        } else {
            out.label[i] = 1;
            out.robot += 1;
        }
    }
    out
}

fn draw_depth(
    root: &Canvas<'_>,
    shot: &Snapshot,
    labels: &Labels,
    (img_w, img_h): (i32, i32),
    (near, far): (f64, f64),
) -> Result<()> {
    let (w, h) = (shot.depth.width as usize, shot.depth.height as usize);
    for y in 0..img_h {
        let v = ((f64::from(y) / SCALE) as usize).min(h.saturating_sub(1));
        for x in 0..img_w {
            let u = ((f64::from(x) / SCALE) as usize).min(w.saturating_sub(1));
            let i = v * w + u;
            let d = f64::from(shot.depth.depth_m.get(i).copied().unwrap_or(0.0));
            let mut c = if d > 0.0 {
                ramp((d - near) / (far - near))
            } else {
                RGBColor(0, 0, 0)
            };
            let tint = match labels.label.get(i) {
                Some(1) => Some((ROBOT_TINT, 0.55)),
                Some(2) => Some((SUPPORT_TINT, 0.6)),
                _ => None,
            };
            if let Some((t, f)) = tint {
                let m = |a: u8, b: u8| (f64::from(a) * (1.0 - f) + f64::from(b) * f) as u8;
                c = RGBColor(m(c.0, t.0), m(c.1, t.1), m(c.2, t.2));
            }
            root.draw_pixel((x, y + TITLE_H), &c).map_err(pe)?;
        }
    }
    Ok(())
}

fn projector(data: &SessionData, setup: &Setup, shot: &Snapshot) -> Result<Projector> {
    let world_from_camera = setup
        .config
        .world_from_camera
        .clone()
        .map_err(|e| anyhow::anyhow!("camera pose from the config: {e}"))?;
    let k = setup.config.intrinsics;
    let (fx, fy, cx, cy) = match &data.camera {
        Some(c) if c.width == shot.depth.width => (c.fx, c.fy, c.cx, c.cy),
        _ => (k.fx, k.fy, k.cx, k.cy),
    };
    Ok(Projector {
        camera_from_world: world_from_camera.inverse(),
        world_from_camera,
        fx,
        fy,
        cx,
        cy,
    })
}

/// Spheres, arrows, closest points; returns the number of spheres drawn.
fn overlay(
    root: &Canvas<'_>,
    data: &SessionData,
    setup: &Setup,
    shot: &Snapshot,
    projector: &Projector,
    notes: &mut Vec<String>,
) -> Result<usize> {
    let points = shot.distances.as_ref().map_or(&[][..], |d| &d.points[..]);
    let closest_i = points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.min_distance_m.map(|d| (i, d)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i);
    let centres = sphere_centres(data, setup, shot);
    if centres.is_empty() {
        notes.push("Control spheres not drawn (no arm model or no joint state).".into());
    }
    let to_px = |p: (f64, f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    let rect = (
        (0, TITLE_H),
        (
            (f64::from(shot.depth.width) * SCALE) as i32 - 1,
            TITLE_H + (f64::from(shot.depth.height) * SCALE) as i32 - 1,
        ),
    );
    // Spheres first, arrows on top.
    for (i, (c, r)) in centres.iter().enumerate() {
        let Some(p) = projector.project(c) else {
            continue;
        };
        let r_px = (SCALE * projector.fx * r / p.2).round().max(2.0) as i32;
        let hot = Some(i) == closest_i;
        let style = if hot {
            ARROW.stroke_width(4)
        } else {
            WHITE.stroke_width(2)
        };
        root.draw(&Circle::new(to_px(p), r_px, style)).map_err(pe)?;
    }
    for (i, point) in points.iter().enumerate() {
        let Some(d) = point.min_distance_m else {
            continue;
        };
        let closest = Point3::from(point.closest_point_in_world_m);
        let rep = Vector3::from(point.repulsive_in_world_m_s);
        // Arrow from the sphere centre (else from the closest obstacle point).
        let start = centres.get(i).map_or(closest, |c| c.0);
        if let (Some(a), Some(b)) = (
            projector.project(&start),
            projector.project(&(start + rep * ARROW_M_PER_M_S)),
        ) {
            if let Some((a, b, tip_inside)) = clip(to_px(a), to_px(b), rect) {
                if tip_inside {
                    arrow(root, a, b)?;
                } else {
                    shaft(root, a, b)?;
                }
            }
        }
        if let Some(q) = projector.project(&closest) {
            let hot = Some(i) == closest_i;
            let size = if hot { 9 } else { 6 };
            root.draw(&Cross::new(to_px(q), size, BLACK.stroke_width(5)))
                .map_err(pe)?;
            root.draw(&Cross::new(to_px(q), size, WHITE.stroke_width(2)))
                .map_err(pe)?;
            if hot {
                let name = shot
                    .distances
                    .as_ref()
                    .and_then(|ds| ds.names.get(i))
                    .map_or(String::new(), |n| format!("{n}: "));
                let label = format!("{name}{d:.3} m");
                // A white box above-left of the point, clear of the crosses.
                let font = TextStyle::from((FONT, 20).into_font()).color(&BLACK);
                let (tw, th) = root.estimate_text_size(&label, &font).map_err(pe)?;
                let (tw, th) = (tw as i32, th as i32);
                let at = (to_px(q).0 - tw - 30, to_px(q).1 - th - 30);
                root.draw(&Rectangle::new(
                    [(at.0 - 6, at.1 - 4), (at.0 + tw + 6, at.1 + th + 4)],
                    WHITE.mix(0.85).filled(),
                ))
                .map_err(pe)?;
                root.draw_text(&label, &font, at).map_err(pe)?;
            }
        }
    }
    Ok(centres.len())
}

/// Control-sphere centres (world, m) and radii (m) at the frame's capture time.
fn sphere_centres(data: &SessionData, setup: &Setup, shot: &Snapshot) -> Vec<(Point3<f64>, f64)> {
    let Ok(k) = &setup.kinematics else {
        return Vec::new();
    };
    let i = data.measured.partition_point(|s| s.t_s < shot.t_s);
    let nearest = [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|i| data.measured.get(i))
        .min_by(|a, b| {
            (a.t_s - shot.t_s)
                .abs()
                .total_cmp(&(b.t_s - shot.t_s).abs())
        });
    let Some(q) = nearest else {
        return Vec::new();
    };
    let mut poses = LinkPoses::new(&k.chain);
    k.chain.forward(&q.position_rad, &mut poses);
    let mut centres = vec![Point3::origin(); k.points.len()];
    k.points.positions_in_world(&poses, &mut centres);
    centres
        .into_iter()
        .enumerate()
        .map(|(i, c)| (c, k.points.radius_m(i)))
        .collect()
}
