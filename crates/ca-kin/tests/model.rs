//! Loading rules, collision primitives, control points and the table gradient.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use ca_depth::Primitive;
use ca_kin::{
    default_control_points, Chain, ControlPointSpec, ControlPoints, KinError, LinkPoses,
    TableAvoidance, TableAvoidanceParams, DOF,
};
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A URDF with `n` revolute joints in series plus optional extra XML.
fn serial_urdf(n: usize, joint_type: &str, extra: &str) -> String {
    let mut s = String::from("<robot name=\"t\"><link name=\"l0\"/>");
    for i in 1..=n {
        s += &format!(
            "<link name=\"l{i}\"/><joint name=\"j{i}\" type=\"{joint_type}\">\
             <parent link=\"l{}\"/><child link=\"l{i}\"/><origin xyz=\"0 0 0.1\"/>\
             <axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
            i - 1
        );
    }
    s + extra + "</robot>"
}

fn load_err(text: &str) -> KinError {
    Chain::from_urdf_str(text).expect_err("must be rejected")
}

#[test]
fn loading_rejects_bad_urdfs_with_clear_errors() {
    assert!(Chain::from_urdf_str(&serial_urdf(7, "revolute", "")).is_ok());
    let missing = Chain::from_urdf_path(std::path::Path::new("/nonexistent/arm.urdf"));
    assert!(matches!(missing, Err(KinError::Read { .. })));
    assert!(matches!(
        load_err("<robot name=\"x\"><link"),
        KinError::Parse { .. }
    ));
    assert!(matches!(load_err("not xml at all"), KinError::Parse { .. }));
    assert!(matches!(
        load_err(&serial_urdf(6, "revolute", "")),
        KinError::JointCount {
            found: 6,
            expected: 7
        }
    ));
    assert!(matches!(
        load_err(&serial_urdf(7, "prismatic", "")),
        KinError::UnsupportedJoint { .. }
    ));
    let branch = "<link name=\"cam\"/><joint name=\"jc\" type=\"fixed\">\
                  <parent link=\"l3\"/><child link=\"cam\"/></joint>";
    let err = load_err(&serial_urdf(7, "revolute", branch));
    assert!(matches!(err, KinError::NotSerial { .. }));
    assert!(err.to_string().contains("\"l3\""), "{err}");
    let island = "<link name=\"lonely\"/>";
    assert!(matches!(
        load_err(&serial_urdf(7, "revolute", island)),
        KinError::NotSerial { .. }
    ));
    let dangling = "<link name=\"x\"/><joint name=\"jx\" type=\"fixed\">\
                    <parent link=\"l7\"/><child link=\"nowhere\"/></joint>";
    assert!(matches!(
        load_err(&serial_urdf(7, "revolute", dangling)),
        KinError::NotSerial { .. }
    ));
    let zero_axis = serial_urdf(7, "revolute", "").replacen("0 0 1", "0 0 0", 1);
    assert!(matches!(load_err(&zero_axis), KinError::BadJoint { .. }));
    for err in [missing.unwrap_err(), load_err("<robot name=\"x\"><link")] {
        assert!(!err.to_string().contains('\n'), "one line: {err}");
    }
}

#[test]
fn fixed_joints_and_rpy_origins_compose_like_urdf() {
    // Two fixed frames with rotated origins before the first joint and after the last.
    let pre = serial_urdf(7, "revolute", "").replacen(
        "<origin xyz=\"0 0 0.1\"/>",
        "<origin xyz=\"0.1 0 0.1\" rpy=\"0 1.5707963267948966 0\"/>",
        1,
    );
    let tool = "<link name=\"tool\"/><joint name=\"jt\" type=\"fixed\"><parent link=\"l7\"/>\
                <child link=\"tool\"/><origin xyz=\"0 0 0.05\" rpy=\"0 0 0\"/></joint>";
    let chain = Chain::from_urdf_str(&(pre.replace("</robot>", "") + tool + "</robot>")).unwrap();
    assert_eq!(chain.tip_link(), "tool");
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&[0.0; DOF], &mut poses);
    // Pitch +90° maps the child z axis onto the parent's +x: the chain extends along +x.
    let tip = poses.world_from_tool().translation.vector;
    assert!(
        (tip - Vector3::new(0.1 + 6.0 * 0.1 + 0.05, 0.0, 0.1)).norm() < 1e-12,
        "{tip}"
    );
}

#[test]
fn lwr4_has_one_capsule_or_sphere_per_link() {
    let chain = common::lwr4();
    assert_eq!(chain.num_primitives(), 8);
    assert_eq!(chain.ignored_collision_elements(), 0);
    assert_eq!(chain.primitive_buffer().len(), 8);
    // The base and link 1 carry one capsule each (the URDF), listed first.
    let links: Vec<_> = (0..8).map(|i| chain.primitive_link(i).unwrap()).collect();
    assert_eq!(
        chain.mounted_primitives(),
        2,
        "links per primitive: {links:?}"
    );
    assert!(links[..2].iter().all(|&l| l <= 1) && links[2..].iter().all(|&l| l > 1));
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&[0.0; DOF], &mut poses);
    let mut prims = [Primitive::Sphere(ca_depth::Sphere {
        center: Point3::origin(),
        radius_m: 0.0,
    }); 8];
    assert_eq!(
        chain.collision_primitives(&poses, &Isometry3::identity(), &mut prims),
        8
    );
    // Lowest point of the robot at q = 0: the base capsule, 0.01 m above the table.
    let lowest = prims
        .iter()
        .map(|p| match p {
            Primitive::Sphere(s) => s.center.z - s.radius_m,
            Primitive::Capsule(c) => c.a.z.min(c.b.z) - c.radius_m,
        })
        .fold(f64::INFINITY, f64::min);
    assert!((lowest - 0.01).abs() < 1e-12, "{lowest}");
    // Highest point: the flange capsule ends exactly at the flange face.
    let Primitive::Capsule(flange) = prims[7] else {
        panic!("flange is a capsule")
    };
    assert!((flange.b.z + flange.radius_m - 1.1785).abs() < 1e-12);
    assert!((flange.radius_m - 0.04).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn primitives_in_any_frame_follow_the_links(seed in any::<u64>()) {
        let chain = common::lwr4();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q = common::random_q(&chain, &mut rng);
        let mut poses = LinkPoses::new(&chain);
        chain.forward(&q, &mut poses);
        let zero = Primitive::Sphere(ca_depth::Sphere { center: Point3::origin(), radius_m: 0.0 });
        let mut in_world = [zero; 8];
        let mut in_camera = [zero; 8];
        chain.collision_primitives(&poses, &Isometry3::identity(), &mut in_world);
        let camera_from_world = Isometry3::new(
            Vector3::new(rng.gen_range(-2.0..2.0), 0.3, 2.0),
            Vector3::new(0.3, rng.gen_range(-3.0..3.0), 0.1),
        );
        chain.collision_primitives(&poses, &camera_from_world, &mut in_camera);
        // Every joint axis point A1..A7 lies inside the robot's own geometry.
        for j in 0..DOF {
            let origin = Point3::from(poses.world_from_link(chain.joint_link(j).unwrap()).translation.vector);
            let inside = in_world.iter().any(|p| p.distance_to_point(&origin) <= 1e-9);
            prop_assert!(inside, "A{} not inside", j + 1);
            // The same test in the camera frame agrees (rigid motion preserves distances).
            let d_world = in_world.iter().map(|p| p.distance_to_point(&origin)).fold(f64::INFINITY, f64::min);
            let o_cam = camera_from_world * origin;
            let d_cam = in_camera.iter().map(|p| p.distance_to_point(&o_cam)).fold(f64::INFINITY, f64::min);
            prop_assert!((d_world - d_cam).abs() < 1e-9);
        }
    }

    #[test]
    fn default_control_spheres_cover_the_moving_links(seed in any::<u64>()) {
        let chain = common::lwr4();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q = common::random_q(&chain, &mut rng);
        let points = ControlPoints::new(&chain, &default_control_points()).unwrap();
        let mut poses = LinkPoses::new(&chain);
        chain.forward(&q, &mut poses);
        let mut centres = vec![Point3::origin(); points.len()];
        points.positions_in_world(&poses, &mut centres);
        let zero = Primitive::Sphere(ca_depth::Sphere { center: Point3::origin(), radius_m: 0.0 });
        let mut prims = [zero; 8];
        chain.collision_primitives(&poses, &Isometry3::identity(), &mut prims);
        // Random points on the axes of the moving links' primitives (links 2..7, A2 up),
        // pushed out to the primitive's surface in a random direction.
        for (i, prim) in prims.iter().enumerate().skip(2) {
            for _ in 0..20 {
                let (axis_point, radius) = match prim {
                    Primitive::Sphere(s) => (s.center, s.radius_m),
                    Primitive::Capsule(c) => (c.a + (c.b - c.a) * rng.gen_range(0.0..1.0), c.radius_m),
                };
                let dir = Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                let surface = axis_point + dir.normalize() * radius;
                let covered = (0..points.len()).any(|k| (surface - centres[k]).norm() <= points.radius_m(k) + 1e-9);
                prop_assert!(covered, "primitive {i} point {surface} not covered");
            }
        }
    }
}

#[test]
fn tool_point_is_first_and_at_the_tool_frame() {
    let chain = common::lwr4();
    let specs = default_control_points();
    assert!((8..=12).contains(&specs.len()));
    let points = ControlPoints::new(&chain, &specs).unwrap();
    assert_eq!(points.names()[0], "tool");
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&[0.3, 0.5, -0.2, -1.0, 0.4, 0.9, 0.1], &mut poses);
    let mut centres = [Point3::origin(); 10];
    points.positions_in_world(&poses, &mut centres);
    assert_eq!(
        centres[0].coords,
        poses.world_from_tool().translation.vector
    );
    let jac = points.jacobian(&chain, &poses, 0);
    assert!((jac - chain.tool_jacobian(&poses).fixed_rows::<3>(0)).amax() < 1e-15);
}

#[test]
fn control_points_reject_unknown_links_and_bad_radii() {
    let chain = common::lwr4();
    let spec = |link: &str, r: f64| ControlPointSpec {
        name: "p".into(),
        link: link.into(),
        offset_in_link_m: [0.0; 3],
        radius_m: r,
    };
    assert!(matches!(
        ControlPoints::new(&chain, &[spec("lwr_link_9", 0.1)]),
        Err(KinError::UnknownLink { .. })
    ));
    assert!(ControlPoints::new(&chain, &[spec("lwr_link_3", f64::NAN)]).is_err());
    assert!(ControlPoints::new(&chain, &[spec("lwr_link_3", -0.1)]).is_err());
    assert!(ControlPoints::new(&chain, &[]).is_err());
    assert!(
        ControlPoints::new(&chain, &[spec("lwr_link_3", 0.1), spec("lwr_link_4", 0.1)]).is_err()
    );
}

#[test]
fn elbow_gradient_increases_elbow_height() {
    let chain = common::lwr4();
    let table = TableAvoidance::new(&chain, &TableAvoidanceParams::default()).unwrap();
    let elbow = chain.link_index("lwr_link_4").unwrap();
    let height = |q: &[f64; DOF]| {
        let mut poses = LinkPoses::new(&chain);
        chain.forward(q, &mut poses);
        poses.world_from_link(elbow).translation.z
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut tested = 0;
    while tested < 50 {
        let mut q = common::random_q(&chain, &mut rng);
        q[1] = rng.gen_range(1.75..2.09); // shoulder tipped far: elbow below 0.2 m
        let mut poses = LinkPoses::new(&chain);
        chain.forward(&q, &mut poses);
        let h0 = height(&q);
        if h0 >= table.min_height_m() {
            continue;
        }
        let grad = table.gradient(&chain, &poses);
        assert!(grad.iter().any(|g| g.abs() > 1e-6));
        // Integrate the gradient flow with small Euler steps (checked against FK, not the
        // Jacobian): the elbow rises.
        let mut q_next = q;
        for (qj, g) in q_next.iter_mut().zip(grad) {
            *qj += 1e-3 * g;
        }
        assert!(height(&q_next) > h0, "elbow went down at {q:?}");
        tested += 1;
    }
    // High elbow: no null-space motion at all.
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&[0.0, 0.3, 0.0, -0.5, 0.0, 0.0, 0.0], &mut poses);
    assert_eq!(table.gradient(&chain, &poses), [0.0; DOF]);
}

#[test]
fn table_params_parse_from_config_text() {
    let params: TableAvoidanceParams = serde_json::from_str(
        r#"{"points": [{"link": "lwr_link_4"}, {"link": "lwr_link_6", "offset_in_link_m": [0, 0, 0.05]}],
            "clearance_m": 0.1}"#,
    )
    .unwrap();
    assert_eq!(params.points.len(), 2);
    assert_eq!(params.gain, TableAvoidanceParams::default().gain);
    let bad: Result<TableAvoidanceParams, _> = serde_json::from_str(r#"{"clearance": 0.1}"#);
    assert!(bad.is_err(), "unknown keys are rejected");
}
