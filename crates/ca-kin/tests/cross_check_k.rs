//! Independent cross-check: FK and the tool Jacobian of `models/lwr4.urdf` against the
//! openrr `k` crate (its own URDF reader, urdf-rs 0.9, and its own nalgebra), compared as
//! plain f64 arrays.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ca_kin::{LinkPoses, DOF};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn fk_and_tool_jacobian_agree_with_the_k_crate() {
    let ours = common::lwr4();
    let theirs = k::Chain::<f64>::from_urdf_file(common::lwr4_path()).unwrap();
    let tool = theirs.find_link("lwr_tool").expect("k sees the tool link");
    let arm = k::SerialChain::from_end(tool);
    assert_eq!(arm.dof(), DOF);
    let names: Vec<String> = arm.iter_joints().map(|j| j.name.clone()).collect();
    assert_eq!(names, ours.joint_names().to_vec());

    let mut rng = ChaCha8Rng::seed_from_u64(2012);
    let mut poses = LinkPoses::new(&ours);
    for trial in 0..200 {
        let q = if trial == 0 {
            [0.0; DOF]
        } else {
            common::random_q(&ours, &mut rng)
        };
        ours.forward(&q, &mut poses);
        arm.set_joint_positions(&q).unwrap();
        arm.update_transforms();

        // Every link frame (position and rotation matrix).
        for (i, name) in ours.link_names().iter().enumerate().skip(1) {
            let node = theirs.find_link(name).expect("link known to k");
            let t = node.world_transform().expect("k updated its transforms");
            let (tk, rk) = (t.translation.vector, t.rotation.to_rotation_matrix());
            let mine = poses.world_from_link(i);
            let (tm, rm) = (mine.translation.vector, mine.rotation.to_rotation_matrix());
            for r in 0..3 {
                assert!((tk[r] - tm[r]).abs() < 1e-12, "{name} position at {q:?}");
                for c in 0..3 {
                    let (a, b) = (rk.matrix()[(r, c)], rm.matrix()[(r, c)]);
                    assert!((a - b).abs() < 1e-12, "{name} rotation at {q:?}");
                }
            }
        }

        // Tool Jacobian: k's rows are also vx vy vz wx wy wz.
        let jk = k::jacobian(&arm);
        let jm = ours.tool_jacobian(&poses);
        assert_eq!((jk.nrows(), jk.ncols()), (6, DOF));
        for r in 0..6 {
            for c in 0..DOF {
                assert!(
                    (jk[(r, c)] - jm[(r, c)]).abs() < 1e-12,
                    "J[{r},{c}] at {q:?}"
                );
            }
        }
    }
}
