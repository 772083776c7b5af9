//! Writes the distance bench/test fixture: a VGA 16-bit PNG (millimetres) of the lab scene
//! with the arm and a person next to it, plus the whole-arm query JSON.
//!
//! Run from the repository root:
//! `cargo run -p ca-depth --example make_fixture -- fixtures/depth_frames`
//!
//! Scene (world = robot base frame, z up, metres; SPEC §6 / paper §VI): table top at z = 0
//! (x −0.5..1.0, y −0.8..0.8), floor at z = −0.75, wall at x = −1.2; Kinect at (2.0, 0, 1.2)
//! — 2 m planar distance and 1.2 m height from the base — looking at the robot base. The
//! arm (capsules r = 0.07 m, base r = 0.09 m) reaches forward and to the side in a plausible
//! LWR IV pose; a person (torso, head, legs, arm capsules) stands in front of the table
//! beside it, the right hand ≈ 0.1 m from the end effector. Noise-free ray casting, valid
//! range 0.5–4.0 m (else 0). The arm is left in the image (no self-filter): the bench
//! measures the kernel's worst case, where the arm's own pixels fill every window.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use ca_depth::{Camera, CameraIntrinsics, Capsule, DepthFrame, Primitive, Sphere};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

fn capsule(a: [f64; 3], b: [f64; 3], r: f64) -> Primitive {
    Primitive::Capsule(Capsule {
        a: Point3::from(a),
        b: Point3::from(b),
        radius_m: r,
    })
}

fn sphere(c: [f64; 3], r: f64) -> Primitive {
    Primitive::Sphere(Sphere {
        center: Point3::from(c),
        radius_m: r,
    })
}

/// World pose of an optical frame at `eye` looking at `target` (x right, y down, z forward).
fn look_at(eye: Point3<f64>, target: Point3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(Translation3::from(eye.coords), UnitQuaternion::from(rot))
}

/// Ray parameter (planar depth) of the hit with an axis-aligned box (slab method).
fn ray_box(o: &Point3<f64>, d: &Vector3<f64>, lo: [f64; 3], hi: [f64; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for i in 0..3 {
        let (a, b) = ((lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

fn main() {
    let out_dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "fixtures/depth_frames".into()),
    );
    let intr = CameraIntrinsics::kinect_vga();
    Camera::new(intr).unwrap(); // validates the intrinsics
    let world_from_camera = look_at(Point3::new(2.0, 0.0, 1.2), Point3::origin());
    let camera_from_world = world_from_camera.inverse();

    // The arm, joint points of a forward-reaching pose (A2, elbow A4, wrist A6, flange).
    let a2 = [0.0, 0.0, 0.3105];
    let elbow = [0.2, 0.1, 0.657];
    let wrist = [0.55, 0.15, 0.5];
    let flange = [0.6, 0.15, 0.44];
    let arm = [
        capsule([0.0, 0.0, 0.0], a2, 0.09),
        capsule(a2, elbow, 0.07),
        capsule(elbow, wrist, 0.07),
        capsule(wrist, flange, 0.05),
    ];
    let person = [
        capsule([1.25, 0.45, 0.05], [1.25, 0.45, 0.5], 0.16), // torso
        sphere([1.25, 0.45, 0.82], 0.11),                     // head
        capsule([1.25, 0.36, -0.75], [1.25, 0.38, -0.05], 0.08), // legs
        capsule([1.25, 0.56, -0.75], [1.25, 0.54, -0.05], 0.08),
        capsule([1.2, 0.3, 0.48], [0.95, 0.22, 0.35], 0.05), // right upper arm
        capsule([0.95, 0.22, 0.35], [0.72, 0.18, 0.44], 0.045), // forearm, hand near the EE
        capsule([1.25, 0.62, 0.48], [1.25, 0.66, 0.05], 0.05), // left arm, hanging
    ];
    let prims: Vec<Primitive> = arm
        .iter()
        .chain(person.iter())
        .map(|p| p.transformed(&camera_from_world))
        .collect();

    let eye = Point3::from(world_from_camera.translation.vector);
    let rot = world_from_camera.rotation;
    let mut m = vec![0.0f32; 640 * 480];
    for v in 0..480u32 {
        for u in 0..640u32 {
            let (xf, yf) = (
                (f64::from(u) - intr.cx) / intr.fx,
                (f64::from(v) - intr.cy) / intr.fy,
            );
            let dir = rot * Vector3::new(xf, yf, 1.0); // world direction, t = planar depth
            let mut t = f64::INFINITY;
            let floor = (-0.75 - eye.z) / dir.z;
            let wall = (-1.2 - eye.x) / dir.x;
            for hit in [floor, wall] {
                if hit > 0.0 {
                    t = t.min(hit);
                }
            }
            if let Some(hit) = ray_box(&eye, &dir, [-0.5, -0.8, -0.75], [1.0, 0.8, 0.0]) {
                t = t.min(hit);
            }
            for p in &prims {
                if let Some(hit) = p.ray_hit_depth(xf, yf) {
                    t = t.min(hit);
                }
            }
            if (0.5..=4.0).contains(&t) {
                m[(v * 640 + u) as usize] = t as f32;
            }
        }
    }
    let frame = DepthFrame::from_m_f32(640, 480, &m).unwrap();
    std::fs::create_dir_all(&out_dir).unwrap();
    frame
        .save_png_mm(&out_dir.join("lab_person_vga.png"))
        .unwrap();

    // Whole-arm control points (world), the end effector first (paper: the primary point).
    let lerp = |a: [f64; 3], b: [f64; 3], s: f64| {
        [
            a[0] + (b[0] - a[0]) * s,
            a[1] + (b[1] - a[1]) * s,
            a[2] + (b[2] - a[2]) * s,
        ]
    };
    let points: Vec<(&str, [f64; 3], f64)> = vec![
        ("ee", [0.62, 0.15, 0.41], 0.08),
        ("wrist", wrist, 0.09),
        ("forearm_2", lerp(elbow, wrist, 2.0 / 3.0), 0.09),
        ("forearm_1", lerp(elbow, wrist, 1.0 / 3.0), 0.09),
        ("elbow", elbow, 0.1),
        ("upper_arm_2", lerp(a2, elbow, 2.0 / 3.0), 0.09),
        ("upper_arm_1", lerp(a2, elbow, 1.0 / 3.0), 0.09),
        ("shoulder", a2, 0.1),
        ("base", [0.0, 0.0, 0.15], 0.11),
    ];
    let pts_json: Vec<serde_json::Value> = points
        .iter()
        .map(|(name, w, r)| {
            let c = camera_from_world * Point3::from(*w);
            let round = |x: f64| (x * 1e5).round() / 1e5;
            serde_json::json!({
                "name": name,
                "center_in_camera_m": [round(c.x), round(c.y), round(c.z)],
                "radius_m": r,
            })
        })
        .collect();
    let query = serde_json::json!({
        "camera": serde_json::to_value(intr).unwrap(),
        "rho_m": 0.4,
        "alpha": 6.0,
        "v_max_m_s": 0.5,
        "points": pts_json,
    });
    let text = serde_json::to_string_pretty(&query).unwrap() + "\n";
    std::fs::write(out_dir.join("lab_person_vga_query.json"), text).unwrap();
    let valid = m.iter().filter(|&&d| d > 0.0).count();
    println!("wrote {} ({} valid pixels)", out_dir.display(), valid);
}
