//! The C++ side of the Ruckig backend: `cpp/ruckig7.{hpp,cpp}`, our own bridge to the
//! upstream core's `ruckig::Ruckig<7>` (compiled by `build.rs` against the headers of the
//! `ruckig` crate, linked with that crate's build of the core), through `cxx`.
//!
//! `cxx` checks every signature on both sides at build time; the `unsafe extern` block is
//! the form `cxx` requires, and no call below is unsafe to make from Rust.
#![allow(unsafe_code)]

#[cxx::bridge(namespace = "ca_traj")]
pub(crate) mod ffi {
    /// Velocity, acceleration and jerk bounds per joint (rad/s, rad/s², rad/s³).
    struct Limits7 {
        max_velocity: [f64; 7],
        max_acceleration: [f64; 7],
        max_jerk: [f64; 7],
    }

    /// One joint state (rad, rad/s, rad/s²).
    struct Sample7 {
        position: [f64; 7],
        velocity: [f64; 7],
        acceleration: [f64; 7],
    }

    unsafe extern "C++" {
        include!("ca-traj/cpp/ruckig7.hpp");

        type Ruckig7;

        fn ruckig7_new(limits: &Limits7, period_s: f64) -> UniquePtr<Ruckig7>;
        fn step(
            self: Pin<&mut Ruckig7>,
            current: &Sample7,
            target_velocity: &[f64; 7],
            next: &mut Sample7,
        ) -> i32;
        fn time_to_target_s(self: &Ruckig7) -> f64;
        fn reset(self: Pin<&mut Ruckig7>);
    }
}
