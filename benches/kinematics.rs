//! Per-cycle kinematics of the LWR IV: FK + tool Jacobian + all control-point positions
//! (what the 1 kHz loop needs), beside FK alone, the full cycle with the DLS inverse and
//! null-space projector, and the same FK + Jacobian in the openrr `k` crate as a baseline
//! measured in the same run (allocation per call, `Vec`/`DMatrix`).

use std::hint::black_box;
use std::path::PathBuf;

use ca_kin::{
    default_control_points, dls_inverse_6x7, null_space_projector, Chain, ControlPoints,
    DampingParams, LinkPoses, DOF,
};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/lwr4.urdf")
}

/// 64 seeded configurations inside the joint limits.
fn configs(chain: &Chain) -> Vec<[f64; DOF]> {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let (lo, hi) = (chain.position_min_rad(), chain.position_max_rad());
    (0..64)
        .map(|_| std::array::from_fn(|j| rng.gen_range(lo[j]..hi[j])))
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let Ok(chain) = Chain::from_urdf_path(&model_path()) else {
        eprintln!("models/lwr4.urdf does not load; nothing to bench");
        return;
    };
    let Ok(points) = ControlPoints::new(&chain, &default_control_points()) else {
        return;
    };
    let qs = configs(&chain);
    let mut poses = LinkPoses::new(&chain);
    let mut centres = vec![Point3::origin(); points.len()];
    let damping = DampingParams::default();

    let mut group = c.benchmark_group("kinematics");
    group.throughput(Throughput::Elements(1));
    let mut i = 0;
    group.bench_function("fk", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            chain.forward(black_box(&qs[i]), &mut poses);
            black_box(poses.world_from_tool());
        })
    });
    group.bench_function("cycle_fk_jacobian_points", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            chain.forward(black_box(&qs[i]), &mut poses);
            let jac = chain.tool_jacobian(&poses);
            points.positions_in_world(&poses, &mut centres);
            black_box((jac, &centres));
        })
    });
    group.bench_function("cycle_plus_dls_null_space", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            chain.forward(black_box(&qs[i]), &mut poses);
            let jac = chain.tool_jacobian(&poses);
            points.positions_in_world(&poses, &mut centres);
            let pinv = dls_inverse_6x7(&jac, &damping);
            let null = null_space_projector(&jac, &pinv);
            black_box((pinv, null, &centres));
        })
    });
    if let Ok(k_chain) = k::Chain::<f64>::from_urdf_file(model_path()) {
        if let Some(tool) = k_chain.find_link("lwr_tool") {
            let arm = k::SerialChain::from_end(tool);
            group.bench_function("baseline_k_crate_fk_jacobian", |b| {
                b.iter(|| {
                    i = (i + 1) % qs.len();
                    if arm.set_joint_positions(black_box(&qs[i])).is_ok() {
                        black_box(arm.update_transforms());
                        black_box(k::jacobian(&arm));
                    }
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
