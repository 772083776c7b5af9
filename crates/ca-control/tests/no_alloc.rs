//! The per-cycle contract of the library: once built, the control core's cycle (with fault
//! edges and records going to a sink, per-cycle distances included) and the per-frame
//! perception (with the candidate extraction and the package swap) allocate nothing. A
//! counting global allocator over all threads (perception runs on rayon's pool) proves it.
//! One test per file, so no other test allocates while it counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_control::{
    CapturedFrame, ControlCore, Controller, CycleRecord, FaultEvent, Perception, PerceptionResult,
    RecordSink, Settings,
};
use ca_depth::{Camera, CameraIntrinsics};
use ca_kin::{Chain, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

/// Counts what it is handed, in place.
#[derive(Debug, Default)]
struct Counts {
    cycles: u64,
    faults: u64,
    frames: u64,
    last: CycleRecord,
}

impl RecordSink for Counts {
    fn cycle(&mut self, record: &CycleRecord) {
        self.cycles += 1;
        self.last = *record;
    }
    fn fault(&mut self, _event: &FaultEvent) {
        self.faults += 1;
    }
    fn frame(&mut self, _: &CapturedFrame, _: &Perception, _: &PerceptionResult) {
        self.frames += 1;
    }
}

/// Also with speed and separation monitoring on (the wall is well within S_p: every cycle
/// caps or stops), in both modes. One test: the counter counts every thread's allocations.
#[test]
fn core_cycle_and_perception_do_not_allocate() {
    run_without_allocating(ca_control::SafetyConfig::default());
    for mode in [ca_control::SafetyMode::Avoid, ca_control::SafetyMode::Stop] {
        run_without_allocating(ca_control::SafetyConfig {
            enabled: true,
            mode,
            ..Default::default()
        });
    }
}

fn run_without_allocating(safety: ca_control::SafetyConfig) {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = Chain::from_urdf_path(urdf.as_ref()).unwrap();
    let q0 = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&q0, &mut poses);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    let eye = tool + Vector3::x();
    let world_from_camera = Isometry3::face_towards(&eye, &tool, &-Vector3::z());
    let camera = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let mut frame = CapturedFrame::new(&camera);
    frame.depth.depth_m_mut().fill(1.2); // a wall 20 cm behind the tool
    let blind = CapturedFrame::new(&camera); // all invalid: a NaN fault

    let mut settings = Settings::new(q0, 1_000_000, 33_000_000);
    settings.safety = safety;
    let mut perception = Perception::new(
        &settings.perception,
        chain.clone(),
        &camera,
        world_from_camera,
    )
    .unwrap();
    // Per-cycle distances (issue 19): the frame's candidates swapped into the core.
    perception.enable_per_cycle(0.05).unwrap();
    let mut candidates = perception.candidate_buffer().unwrap();
    let (events, log) = crossbeam_channel::bounded(64);
    let mut result = PerceptionResult::default();
    let mut q = q0;
    // One cycle of the lockstep driver's shape: frames every 33 cycles, a blind stretch
    // (fault raised and cleared), a backend rejection. Returns the allocations of
    // (perception and the core's other calls, the core's cycle).
    let mut cycle = |k: u64, core: &mut ControlCore<Counts>| {
        let count = ca_testkit::allocations_all_threads;
        let t = k * 1_000_000;
        let before = count();
        if k.is_multiple_of(33) {
            let f = if (600..700).contains(&k) {
                &blind
            } else {
                &frame
            };
            perception.process(&f.depth, t, &q, &mut result);
            core.apply_result(&result, t);
            perception.swap_candidates(&mut candidates);
            core.apply_candidates(&mut candidates);
        }
        let mid = count();
        let (out, _) = core.cycle(t, &q);
        q = out.command.position_rad;
        let after_cycle = count();
        core.backend_fault(k == 1500, t);
        (mid - before + count() - after_cycle, after_cycle - mid)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // Every worker started (a thread's start-up allocates; the counter counts all threads,
    // and on a loaded machine the second worker may otherwise start inside the count).
    pool.broadcast(|_| ());
    // On a worker of the pool, as the realtime driver runs perception (and the core is
    // built on its own thread: Ruckig's handle is not `Send`).
    let (ours, most_in_a_cycle, faults, min_distance) = pool.install(|| {
        let controller = Controller::new(&settings, chain).unwrap();
        let mut core = ControlCore::new(&settings, controller, Counts::default(), events, false);
        for k in 0..100 {
            cycle(k, &mut core); // warm-up
        }
        let (mut ours, mut most) = (0, 0);
        for k in 100..3000 {
            let (other, in_cycle) = cycle(k, &mut core);
            ours += other;
            most = most.max(in_cycle);
        }
        let (faults, min) = (
            core.faults().counts(),
            core.stats().min_control_point_distance_m,
        );
        assert!(
            core.stats().distance_updates > 2000,
            "per-cycle distances ran in {} cycles",
            core.stats().distance_updates
        );
        (ours, most, faults, min)
    });
    assert!(faults.nan >= 1 && faults.backend == 1, "{faults:?}");
    assert!(log.len() >= 4, "fault edges logged: {}", log.len());
    assert!(min_distance.is_some());
    assert_eq!(
        ours, 0,
        "{ours} allocations by perception and the core's fault calls"
    );
    // The core's cycle, the trajectory stage's Ruckig update included (ca-traj's own bridge
    // to Ruckig<7>, `tests/alloc.rs`).
    assert_eq!(
        most_in_a_cycle, 0,
        "{most_in_a_cycle} allocations in one cycle"
    );
}
