//! Test support shared by the workspace: [`CountingAllocator`], the oracle of the
//! no-allocation tests ("per-cycle and per-frame calls allocate nothing once built"), and
//! [`python`], the interop tests' own Python environment (made under `target/` on first need,
//! see its module).
//!
//! A test binary installs it as its global allocator and reads the counts around the code
//! under test:
//!
//! ```
//! use ca_testkit::{allocations_this_thread, CountingAllocator};
//!
//! #[global_allocator]
//! static GLOBAL: CountingAllocator = CountingAllocator;
//!
//! fn main() {
//!     let before = allocations_this_thread();
//!     let v: Vec<u8> = Vec::with_capacity(16);
//!     assert_eq!(allocations_this_thread() - before, 1);
//!     drop(v);
//! }
//! ```
//!
//! The tests use it as a dev-dependency; the daemon installs [`CountingAllocator`] too, with
//! counting off ([`set_counting`]) unless `session.count_allocations` asks for the control
//! thread's count. Besides ca-traj's cxx bridge declarations it is the one place of the
//! workspace that allows `unsafe` (implementing [`GlobalAlloc`] requires it).
#![allow(unsafe_code)]
#![warn(missing_docs)]

mod python;

pub use python::{python, workspace_root};

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

static ALL_THREADS: AtomicUsize = AtomicUsize::new(0);

/// Whether allocations are counted (on by default, as the tests need; a binary that installs
/// the allocator for an optional whole-session count switches it off until asked).
static COUNTING: AtomicBool = AtomicBool::new(true);

/// Switches counting on or off for the whole process (allocation itself is unaffected; off,
/// an allocation costs one relaxed atomic load more than the system allocator's).
pub fn set_counting(on: bool) {
    COUNTING.store(on, Ordering::SeqCst);
}

/// Whether [`CountingAllocator`] counts (see [`set_counting`]).
pub fn counting() -> bool {
    COUNTING.load(Ordering::Relaxed)
}

thread_local! {
    static THIS_THREAD: Cell<usize> = const { Cell::new(0) };
    static LARGEST_THIS_THREAD: Cell<usize> = const { Cell::new(0) };
}

pub mod crafted;

/// Forwards every call to the system allocator unchanged and counts each allocation,
/// zeroed allocation and reallocation (frees are not counted), over all threads and per
/// thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

fn count(bytes: usize) {
    if !COUNTING.load(Ordering::Relaxed) {
        return;
    }
    ALL_THREADS.fetch_add(1, Ordering::Relaxed);
    // `try_with`: a thread being torn down may still free or allocate.
    let _ = THIS_THREAD.try_with(|n| n.set(n.get().wrapping_add(1)));
    let _ = LARGEST_THIS_THREAD.try_with(|m| m.set(m.get().max(bytes)));
}

// SAFETY: every method forwards to `System` with the caller's arguments, so it keeps the
// `GlobalAlloc` contract exactly as `System` does; counting touches only an atomic and a
// const-initialised thread-local `Cell`, neither of which allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations so far by every thread of the process (rayon's pool and the recorder
/// included), while [`CountingAllocator`] is the global allocator.
pub fn allocations_all_threads() -> usize {
    ALL_THREADS.load(Ordering::SeqCst)
}

/// Allocations so far by the calling thread, while [`CountingAllocator`] is the global
/// allocator (unaffected by what other tests or threads do meanwhile).
pub fn allocations_this_thread() -> usize {
    THIS_THREAD.with(Cell::get)
}

/// The largest single allocation (bytes requested) the calling thread made since the last
/// [`reset_largest_allocation_this_thread`], while [`CountingAllocator`] is the global
/// allocator: the oracle of "bounded memory" tests on crafted input.
pub fn largest_allocation_this_thread() -> usize {
    LARGEST_THIS_THREAD.with(Cell::get)
}

/// Starts a new measurement of [`largest_allocation_this_thread`].
pub fn reset_largest_allocation_this_thread() {
    LARGEST_THIS_THREAD.with(|m| m.set(0));
}
