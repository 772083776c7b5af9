//! Heap allocations per `update`, counted with a counting global allocator (Rust side) and a
//! replacement C++ `operator new` (the Ruckig core's side, which the Rust allocator never
//! sees). Run with `--nocapture` to print the numbers.
//!
//! Replacing the global `operator new`/`delete` is standard C++ ([new.delete], "replaceable
//! allocation functions"); defining the Itanium-ABI symbols in the test binary does exactly
//! that for the statically linked Ruckig core.
#![allow(unsafe_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::ffi::c_void;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use ca_traj::{JointSample, Status, TrajectoryStage, DOF};
use common::{lwr4_limits, PERIOD_NS};

static CXX_NEWS: AtomicUsize = AtomicUsize::new(0);

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

extern "C" {
    fn malloc(size: usize) -> *mut c_void;
    fn free(ptr: *mut c_void);
}

fn cxx_new(size: usize) -> *mut c_void {
    CXX_NEWS.fetch_add(1, Relaxed);
    let ptr = unsafe { malloc(size.max(1)) };
    if ptr.is_null() {
        std::process::abort();
    }
    ptr
}

/// `operator new(size_t)`
#[no_mangle]
extern "C" fn _Znwm(size: usize) -> *mut c_void {
    cxx_new(size)
}
/// `operator new[](size_t)`
#[no_mangle]
extern "C" fn _Znam(size: usize) -> *mut c_void {
    cxx_new(size)
}
/// `operator delete(void*)`
#[no_mangle]
extern "C" fn _ZdlPv(ptr: *mut c_void) {
    unsafe { free(ptr) }
}
/// `operator delete(void*, size_t)`
#[no_mangle]
extern "C" fn _ZdlPvm(ptr: *mut c_void, _size: usize) {
    unsafe { free(ptr) }
}
/// `operator delete[](void*)`
#[no_mangle]
extern "C" fn _ZdaPv(ptr: *mut c_void) {
    unsafe { free(ptr) }
}
/// `operator delete[](void*, size_t)`
#[no_mangle]
extern "C" fn _ZdaPvm(ptr: *mut c_void, _size: usize) {
    unsafe { free(ptr) }
}

/// (Rust allocations, C++ `new`s) per call of `f`, averaged over `n` calls.
fn per_call(n: usize, mut f: impl FnMut(usize)) -> (f64, f64) {
    let (r0, c0) = (
        ca_testkit::allocations_all_threads(),
        CXX_NEWS.load(Relaxed),
    );
    for k in 0..n {
        f(k);
    }
    let (r1, c1) = (
        ca_testkit::allocations_all_threads(),
        CXX_NEWS.load(Relaxed),
    );
    ((r1 - r0) as f64 / n as f64, (c1 - c0) as f64 / n as f64)
}

// One test function: the counters are process-wide and tests run on parallel threads.
#[test]
fn allocations_per_update() {
    // The C++ replacement is really linked in: constructing the stage news C++ objects.
    let before = CXX_NEWS.load(Relaxed);
    let mut stage =
        TrajectoryStage::new(lwr4_limits(), PERIOD_NS, &JointSample::default()).unwrap();
    assert!(
        CXX_NEWS.load(Relaxed) > before,
        "operator new replacement not in effect"
    );
    let mut out = JointSample::default();
    let n = 1000;

    // Cruise: constant target, Ruckig does not recalculate.
    let target = [0.4; DOF];
    for _ in 0..2000 {
        stage.update(&target, &mut out);
    }
    let cruise = per_call(n, |_| {
        stage.update(&target, &mut out);
    });

    // A new target every cycle: Ruckig recalculates every cycle.
    let changing = per_call(n, |k| {
        let v = 0.2 + 0.2 * ((k % 50) as f64 / 50.0);
        stage.update(&[v; DOF], &mut out);
    });

    // Holding a completed stop: the backend is not called.
    stage.request_stop();
    while stage.update(&target, &mut out) != Status::Stopped {}
    let hold = per_call(n, |_| {
        stage.update(&target, &mut out);
    });

    eprintln!("allocations per update (Rust Vec, C++ new):");
    eprintln!("  cruise (no recalculation): {cruise:?}");
    eprintln!("  new target every cycle:    {changing:?}");
    eprintln!("  holding a stop:            {hold:?}");

    // Nothing allocates per cycle, on either side of the bridge to Ruckig<7>, whether Ruckig
    // recalculates or not.
    assert_eq!(hold, (0.0, 0.0));
    assert_eq!(cruise, (0.0, 0.0));
    assert_eq!(changing, (0.0, 0.0));
}
