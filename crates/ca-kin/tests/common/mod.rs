//! Shared helpers for the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use ca_kin::{Chain, DOF};
use rand::Rng;

/// Path of the shipped model.
pub fn lwr4_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lwr4.urdf")
}

/// The shipped model, loaded.
pub fn lwr4() -> Chain {
    Chain::from_urdf_path(&lwr4_path()).expect("models/lwr4.urdf loads")
}

/// A uniformly random configuration inside the joint limits.
pub fn random_q(chain: &Chain, rng: &mut impl Rng) -> [f64; DOF] {
    let (lo, hi) = (chain.position_min_rad(), chain.position_max_rad());
    let mut q = [0.0; DOF];
    for j in 0..DOF {
        q[j] = rng.gen_range(lo[j]..hi[j]);
    }
    q
}
