//! Noise-free renders of analytic scenes are exact, and the windowed rasteriser agrees with a
//! brute-force one-ray-per-pixel reference.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, CameraIntrinsics, Capsule, DepthFrame, Primitive, Sphere};
use ca_sim::{
    BallConfig, BoxConfig, DepthRenderer, HumanConfig, KinectConfig, PlaneConfig, SceneConfig,
    SceneShape, SphereConfig, World,
};
use nalgebra::{Isometry3, Point3, Vector3};

fn empty_scene() -> SceneConfig {
    SceneConfig {
        planes: vec![],
        boxes: vec![],
        spheres: vec![],
        capsules: vec![],
    }
}

fn no_human() -> HumanConfig {
    HumanConfig {
        enabled: false,
        ..HumanConfig::default()
    }
}

/// A camera whose principal point is a pixel centre (320, 240), for symmetric silhouettes.
fn centred_camera() -> Camera {
    Camera::new(CameraIntrinsics {
        width: 640,
        height: 480,
        fx: 575.8,
        fy: 575.8,
        cx: 320.0,
        cy: 240.0,
    })
    .unwrap()
}

fn render(
    scene: &SceneConfig,
    robot: &[Primitive],
    camera: &Camera,
    world_from_camera: &Isometry3<f64>,
) -> DepthFrame {
    let world = World::new(scene, &no_human(), &BallConfig::default()).unwrap();
    let mut renderer = DepthRenderer::new(camera, world_from_camera);
    let mut frame = DepthFrame::new(camera.width(), camera.height());
    renderer.render(&world, robot, &mut frame).unwrap();
    frame
}

fn depth(frame: &DepthFrame, u: u32, v: u32) -> f64 {
    f64::from(frame.depth_m()[(v * frame.width() + u) as usize])
}

#[test]
fn fronto_parallel_plane_renders_its_distance_at_every_pixel() {
    let mut scene = empty_scene();
    scene.planes.push(PlaneConfig {
        name: "wall".into(),
        point_m: [0.0, 0.0, 2.5],
        normal: [0.0, 0.0, -1.0],
    });
    let camera = centred_camera();
    let frame = render(&scene, &[], &camera, &Isometry3::identity());
    assert!(frame.depth_m().iter().all(|&d| d == 2.5_f32));
}

#[test]
fn tilted_plane_pixels_back_project_onto_the_plane() {
    // Camera frame = world frame; plane through (0, 0, 2) with normal tilted 30° about y.
    let n = Vector3::new(
        -(30f64.to_radians().sin()),
        0.1,
        -(30f64.to_radians().cos()),
    )
    .normalize();
    let mut scene = empty_scene();
    scene.planes.push(PlaneConfig {
        name: "slope".into(),
        point_m: [0.0, 0.0, 2.0],
        normal: n.into(),
    });
    let camera = centred_camera();
    let frame = render(&scene, &[], &camera, &Isometry3::identity());
    let mut checked = 0;
    for v in (0..480).step_by(7) {
        for u in (0..640).step_by(7) {
            let d = depth(&frame, u, v);
            assert!(d > 0.0);
            let p = camera.back_project(f64::from(u), f64::from(v), d);
            // f32 storage: 2^-24 relative depth error, a few tenths of a micrometre here.
            assert!(
                n.dot(&(p - Point3::new(0.0, 0.0, 2.0))).abs() < 1e-6,
                "pixel ({u}, {v})"
            );
            checked += 1;
        }
    }
    assert!(checked > 6000);
}

#[test]
fn sphere_depth_at_centre_pixel_and_silhouette_radius_are_exact() {
    let (dist, r) = (2.0_f64, 0.25_f64);
    let mut scene = empty_scene();
    scene.spheres.push(SphereConfig {
        name: "ball".into(),
        center_m: [0.0, 0.0, dist],
        radius_m: r,
    });
    let camera = centred_camera();
    let frame = render(&scene, &[], &camera, &Isometry3::identity());
    // The centre ray meets the front pole.
    assert!((depth(&frame, 320, 240) - (dist - r)).abs() < 1e-6);
    // Silhouette: a circle of angular radius asin(r/D), i.e. R = f·r/√(D² − r²) pixels.
    let radius_px = 575.8 * r / (dist * dist - r * r).sqrt();
    let hits_in_row: Vec<u32> = (0..640).filter(|&u| depth(&frame, u, 240) > 0.0).collect();
    let (first, last) = (hits_in_row[0], *hits_in_row.last().unwrap());
    assert_eq!(f64::from(last - 320), radius_px.floor());
    assert_eq!(f64::from(320 - first), radius_px.floor());
    assert_eq!(
        hits_in_row.len() as u32,
        last - first + 1,
        "silhouette row is contiguous"
    );
    let area = frame.depth_m().iter().filter(|&&d| d > 0.0).count() as f64;
    let expected = std::f64::consts::PI * radius_px * radius_px;
    assert!(
        (area / expected - 1.0).abs() < 0.01,
        "area {area} vs {expected}"
    );
}

#[test]
fn capsule_pixels_lie_on_its_surface_and_nothing_is_in_front() {
    let capsule = Primitive::Capsule(Capsule {
        a: Point3::new(-0.4, -0.1, 1.8),
        b: Point3::new(0.3, 0.15, 2.3),
        radius_m: 0.12,
    });
    let camera = centred_camera();
    let frame = render(&empty_scene(), &[capsule], &camera, &Isometry3::identity());
    let mut hits = 0;
    for v in 0..480 {
        for u in 0..640 {
            let d = depth(&frame, u, v);
            if d == 0.0 {
                continue;
            }
            hits += 1;
            let p = camera.back_project(f64::from(u), f64::from(v), d);
            assert!(capsule.distance_to_point(&p).abs() < 1e-6, "on the surface");
            let earlier = camera.back_project(f64::from(u), f64::from(v), d - 1e-4);
            assert!(capsule.distance_to_point(&earlier) > 0.0, "first hit");
        }
    }
    // Projected area ≈ 213 px × 69 px body plus the caps ≈ 18.5k pixels.
    assert!(hits > 15_000, "{hits}");
    // Through the axis midpoint M the ray meets the cylinder r/sin θ (ray length) before M,
    // θ the angle between ray and axis; the pixel nearest M's projection is ≤ 0.5 px off.
    let mid = Point3::new(-0.05, 0.025, 2.05);
    let (u, v, _) = camera.project(&mid).unwrap();
    let ray = mid.coords.normalize();
    let axis = Vector3::new(0.7, 0.25, 0.5).normalize();
    let expected = mid.z - 0.12 / ray.cross(&axis).norm() * ray.z;
    let got = depth(&frame, u.round() as u32, v.round() as u32);
    assert!((got - expected).abs() < 3e-3, "{got} vs {expected}");
}

/// Brute-force reference: every pixel against every solid (no windows).
fn reference(
    world: &World,
    robot: &[Primitive],
    camera: &Camera,
    world_from_camera: &Isometry3<f64>,
) -> Vec<f32> {
    let camera_from_world = world_from_camera.inverse();
    let mut shapes: Vec<SceneShape> = world
        .static_shapes()
        .iter()
        .map(|s| s.shape.transformed(&camera_from_world))
        .collect();
    shapes.extend(
        world
            .obstacles()
            .iter()
            .chain(robot)
            .map(|p| SceneShape::Primitive(p.transformed(&camera_from_world))),
    );
    let k = camera.intrinsics();
    let mut out = vec![0.0_f32; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let xf = (f64::from(u) - k.cx) / k.fx;
            let yf = (f64::from(v) - k.cy) / k.fy;
            let best = shapes
                .iter()
                .filter_map(|s| s.ray_hit_depth(xf, yf))
                .map(|z| z as f32)
                .fold(f32::INFINITY, f32::min);
            out[(v * k.width + u) as usize] = if best.is_finite() { best } else { 0.0 };
        }
    }
    out
}

#[test]
fn renderer_agrees_with_brute_force_reference_on_the_lab_scene() {
    let kinect = KinectConfig::default();
    let world_from_camera = kinect.world_from_camera().unwrap();
    let camera = Camera::new(kinect.intrinsics()).unwrap();
    let mut scene = SceneConfig::default();
    scene.boxes.push(BoxConfig {
        name: "crate".into(),
        center_m: [-0.3, 0.35, 0.1],
        size_m: [0.2, 0.3, 0.2],
        rpy_rad: [0.3, 0.2, 0.9],
    });
    let mut world = World::new(&scene, &HumanConfig::default(), &BallConfig::default()).unwrap();
    let tool = Point3::new(-0.6, 0.0, 0.4);
    world.step(7_000_000_000, &tool);
    let camera_pos = Point3::from(kinect.position_m);
    let robot = [
        Primitive::Capsule(Capsule {
            a: Point3::new(0.0, 0.0, 0.1),
            b: Point3::new(-0.23, 0.0, 0.64),
            radius_m: 0.07,
        }),
        Primitive::Capsule(Capsule {
            a: Point3::new(-0.23, 0.0, 0.64),
            b: tool,
            radius_m: 0.07,
        }),
        Primitive::Sphere(Sphere {
            center: tool,
            radius_m: 0.05,
        }),
        // Crossing the image border with one end far outside the field of view.
        Primitive::Capsule(Capsule {
            a: Point3::new(-0.2, 0.3, 0.3),
            b: Point3::new(-0.2, 4.0, 0.3),
            radius_m: 0.05,
        }),
        // One end behind the camera.
        Primitive::Capsule(Capsule {
            a: camera_pos + Vector3::new(0.5, 0.0, -0.5),
            b: camera_pos + Vector3::new(-1.0, 0.3, -0.6),
            radius_m: 0.04,
        }),
    ];
    let mut renderer = DepthRenderer::new(&camera, &world_from_camera);
    let mut frame = DepthFrame::new(640, 480);
    renderer.render(&world, &robot, &mut frame).unwrap();
    let want = reference(&world, &robot, &camera, &world_from_camera);
    let mismatches = frame
        .depth_m()
        .iter()
        .zip(&want)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(mismatches, 0);
    // The scene is not trivial: the human and the robot are both in view.
    assert!(frame.depth_m().iter().filter(|&&d| d > 0.0).count() > 250_000);
}
