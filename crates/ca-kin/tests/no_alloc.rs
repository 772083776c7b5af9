//! Per-cycle calls do not allocate: a counting global allocator (per thread) proves it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ca_kin::{
    default_control_points, dls_inverse_6x7, null_space_projector, ControlPoints, DampingParams,
    LinkPoses, TableAvoidance, TableAvoidanceParams,
};
use nalgebra::{Isometry3, Point3, Vector3};

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

fn allocations() -> usize {
    ca_testkit::allocations_this_thread()
}

#[test]
fn per_cycle_calls_do_not_allocate() {
    let chain = common::lwr4();
    let points = ControlPoints::new(&chain, &default_control_points()).unwrap();
    let table = TableAvoidance::new(&chain, &TableAvoidanceParams::default()).unwrap();
    let mut poses = LinkPoses::new(&chain);
    let mut centres = vec![Point3::origin(); points.len()];
    let mut prims = chain.primitive_buffer();
    let camera_from_world =
        Isometry3::new(Vector3::new(0.0, 0.5, 2.0), Vector3::new(1.2, 0.0, 0.0));
    let damping = DampingParams::default();
    // Regular, singular (q = 0) and elbow-low configurations, plus NaN input.
    let configs = [
        [0.3, 0.5, -0.2, -1.0, 0.4, 0.9, 0.1],
        [0.0; 7],
        [0.0, 2.0, 0.0, 0.3, 0.0, 0.0, 0.0],
        [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let mut checksum = 0.0;
    let before = allocations();
    for q in &configs {
        chain.forward(q, &mut poses);
        let jac = chain.tool_jacobian(&poses);
        let pinv = dls_inverse_6x7(&jac, &damping);
        let null = null_space_projector(&jac, &pinv);
        let pj = chain.point_jacobian(&poses, 4, &Point3::new(0.0, 0.0, 0.1));
        points.positions_in_world(&poses, &mut centres);
        let pj2 = points.jacobian(&chain, &poses, 3);
        let grad = table.gradient(&chain, &poses);
        chain.collision_primitives(&poses, &camera_from_world, &mut prims);
        checksum += null[(0, 0)] + pj[(0, 0)] + pj2[(1, 1)] + grad[1] + centres[0].z;
    }
    let after = allocations();
    assert_eq!(after - before, 0, "per-cycle calls allocated");
    assert!(
        checksum.is_nan(),
        "NaN configuration propagates instead of panicking"
    );
    // The counter works (it could fail): a Vec allocates.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(allocations() > after, "{}", v.capacity());
}
