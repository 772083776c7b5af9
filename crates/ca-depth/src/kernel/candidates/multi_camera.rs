//! Per-cycle distances with several cameras (issues 19 and 17): every control cycle, each
//! control point's result at its *current* centre under the clearing rule of issue 17,
//! against every camera's latest filtered frame; equal, bit for bit, to
//! [`MultiCameraKernel::compute`](crate::MultiCameraKernel::compute) run at that centre on
//! the same frames with the same clearing flags (tested on random poses within the margin).
//!
//! Per camera k, once per frame of k: a [`CandidateSet`] of k's frame (the pixels whose
//! shadow ray comes within r + ρ + δ of the capture-time centre), each point's candidates
//! that can lie in front of it (d_O < z_P + δ) in scan order, and a copy of k's filtered
//! frame (what the other cameras' clearing tests read). Per cycle, camera k's part is what
//! `MultiCameraKernel` computes for k:
//! - no other camera may clear (one camera, or every other frame stale): the single-camera
//!   kernel's result over k's candidates (the [`CandidateSet`] evaluation);
//! - else the kernel's pass over the pixels behind the moved centre (d_O ≥ d_P′: the
//!   candidate evaluation with the kernel's `depth_floor`, lane sums in the kernel's order),
//!   then the pixels in front of it, packed per point in the kernel's aligned segments of
//!   32 pixels of a row and added through the kernel's own per-segment step
//!   (`front::add_segment`: O′ at depth d_P′, or O where another camera's latest frame
//!   clears O′, the test redone every cycle since O′ moves with d_P′; the weight with
//!   `exp2_approx`), lane sums reduced per band of rows and the bands merged in order as
//!   the kernel does, so the sums are bit for bit the kernel's.
//!
//! The parts are joined as the kernel joins them (the same function).
//!
//! Why a pixel outside camera k's extraction cannot matter, clearing included: a pixel's
//! contribution is either its measured point O = a·d_O or its assumed point O′ = a·d_P′ with
//! d_P′ > d_O, both on its shadow ray {a·t : t ≥ d_O}; the extraction keeps every pixel whose
//! shadow ray comes within r + ρ + δ of the capture-time centre, so a pixel left out is out
//! of range from every centre within δ whichever point it contributes. The clearing test
//! itself reads the *other* cameras' whole frames (copied), not their extractions, so no
//! margin applies to it.
//!
//! Not covered (the caller keeps its per-frame result): a sphere at or behind some
//! camera's plane or absurdly far (the kernel then runs a scalar scan of that camera for
//! every sphere), a centre moved beyond the margin, a camera whose extraction failed.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3};

use super::super::clearing::{CameraRig, ClearingContext, ClearingFrame};
use super::super::front::{add_segment, FrontLanes, FrontPart, FrontPlan, CHUNK, FRONT_BAND_ROWS};
use super::super::lanes::{FAR_M, LANES};
use super::super::multi::{
    add_front, check_rig, dist2, join_parts, sphere_in_reach, MultiPointDistance, Partial,
    WorldSphere, MAX_CAMERAS,
};
use super::super::{ControlSphere, RepulsionParams, SpherePlan, BAND_ROWS};
use super::{CandidateSet, Coverage, SKIP_SLACK_M};
use crate::error::DepthError;
use crate::frame::DepthFrame;
use crate::REMOVED_M;

/// Pad, metres, on the depth below which a candidate can be in front of a moved centre.
const FRONT_PAD_M: f64 = 1e-3;

/// A candidate pixel that may lie in front of its control point: linear index, depth and
/// the move its pixel needs to be in reach (see [`FrontBlock`]).
#[derive(Debug, Clone, Copy, Default)]
struct FrontPixel {
    idx: u32,
    depth_m: f32,
    needs_move_m: f32,
}

/// The front candidates of one point in one aligned segment of [`CHUNK`] pixels of an image
/// row (the kernel's front-pass segment): lane l is pixel `seg`·CHUNK + l of row `row`.
#[derive(Debug, Clone, Copy)]
struct FrontSeg {
    /// Depths, metres (0 in lanes that are not candidates: invalid).
    depth: [f32; CHUNK],
    row: u16,
    seg: u16,
    /// How far, metres, the centre must move from its capture position before a lane's O or
    /// O′ can be in reach: min over the lanes of dist(P, shadow ray) − (r + ρ) (O and O′ lie
    /// on the shadow ray).
    needs_move_m: f32,
}

/// Whether a camera's part holds an extraction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PartState {
    /// No frame of the camera yet: it contributes nothing (its frame reads all removed).
    NoFrame,
    /// Extracted from the camera's latest frame.
    Extracted,
    /// The latest frame's extraction failed: no exact answer with this camera.
    Failed,
}

/// One camera's per-cycle data.
#[derive(Debug)]
struct CameraPart {
    set: CandidateSet,
    camera_from_world: Isometry3<f64>,
    /// Per point: its range of `front` (`usize::MAX` start: the blocks did not fit).
    front_ranges: Vec<(usize, usize)>,
    front: Vec<FrontSeg>,
    /// Scratch of the extraction (the set built by `new` only; a clone gets none).
    scratch: Vec<FrontPixel>,
    /// Scratch of the packing: one band's segments, by (row in band, segment) and as made.
    pack: PackScratch,
    /// The camera's latest filtered frame, row-major (for the other cameras' clearing),
    /// shared with the packages copied from this set ([`SharedFrames`]).
    depth_m: Arc<Vec<f32>>,
    /// Frame buffers given back by the packages (see [`SharedFrames`]).
    spare: SharedFrames,
    state: PartState,
    /// Bumped by every extraction (a copy skips parts it already holds).
    generation: u64,
}

impl Clone for CameraPart {
    /// A copy with the original's room for front candidates (a derived clone would size it
    /// to the candidates held, and the next copy into it would allocate).
    fn clone(&self) -> Self {
        let mut front = Vec::with_capacity(self.front.capacity().max(self.front.len()));
        front.extend_from_slice(&self.front);
        CameraPart {
            set: self.set.clone(),
            camera_from_world: self.camera_from_world,
            front_ranges: self.front_ranges.clone(),
            front,
            scratch: Vec::new(),
            pack: PackScratch::default(),
            // Its own buffer: a clone is independent of the original and its packages.
            depth_m: Arc::new(self.depth_m.to_vec()),
            spare: SharedFrames::default(),
            state: self.state,
            generation: self.generation,
        }
    }
}

/// Per-cycle distances over several cameras (see the module doc): one [`CandidateSet`] and
/// frame copy per camera of a rig. Buffers are sized in [`MultiCandidateSet::new`];
/// [`MultiCandidateSet::extract`], [`MultiCandidateSet::copy_from`] and
/// [`MultiCandidateSet::evaluate`] allocate nothing.
#[derive(Debug, Clone)]
pub struct MultiCandidateSet {
    rig: CameraRig,
    params: RepulsionParams,
    free_space_margin_m: f64,
    self_filter_margin_m: f64,
    parts: Vec<CameraPart>,
    clears: [bool; MAX_CAMERAS],
}

impl MultiCandidateSet {
    /// A set for the cameras of `rig` (1 to [`MAX_CAMERAS`]), up to `max_points` control
    /// points and `max_blocks` packed blocks per camera (see [`CandidateSet::new`]);
    /// `free_space_margin_m` and `self_filter_margin_m` as for
    /// [`crate::MultiCameraKernel::new`]. Nothing is extracted yet: every camera contributes
    /// nothing and clears nothing.
    pub fn new(
        rig: CameraRig,
        params: RepulsionParams,
        free_space_margin_m: f64,
        self_filter_margin_m: f64,
        max_points: usize,
        max_blocks: usize,
    ) -> Result<MultiCandidateSet, DepthError> {
        let n = rig.len();
        check_rig(n, free_space_margin_m, self_filter_margin_m)?;
        let mut parts = Vec::with_capacity(n);
        for k in 0..n {
            let camera = rig.camera(k);
            let pixels = (camera.width() * camera.height()) as usize;
            parts.push(CameraPart {
                set: CandidateSet::new(camera, params, max_points, max_blocks)?,
                camera_from_world: rig.world_from_camera(k).inverse(),
                front_ranges: vec![(0, 0); max_points],
                front: Vec::with_capacity(2 * max_blocks),
                scratch: Vec::with_capacity(max_blocks * LANES),
                pack: PackScratch::new(camera.width() as usize),
                depth_m: Arc::new(vec![REMOVED_M; pixels]),
                spare: SharedFrames::new(),
                state: PartState::NoFrame,
                generation: 0,
            });
        }
        Ok(MultiCandidateSet {
            rig,
            params,
            free_space_margin_m,
            self_filter_margin_m,
            parts,
            clears: [false; MAX_CAMERAS],
        })
    }

    /// The rig.
    pub fn rig(&self) -> &CameraRig {
        &self.rig
    }

    /// Camera `k`'s candidate set (its latest extraction).
    pub fn camera_set(&self, k: usize) -> Option<&CandidateSet> {
        self.parts.get(k).map(|p| &p.set)
    }

    /// Which cameras' latest frames may clear others' assumed points (rig order; cameras
    /// past `clears` clear nothing), as the kernel's [`crate::CameraInput::clears`].
    pub fn set_clears(&mut self, clears: &[bool]) {
        self.clears = [false; MAX_CAMERAS];
        for (c, &x) in self.clears.iter_mut().zip(clears).take(self.rig.len()) {
            *c = x;
        }
    }

    /// Camera `k`'s new latest frame (filtered, captured at `stamp_ns`) and the control
    /// spheres at its capture time (world frame), each allowed to move `margins_m[i]`
    /// metres: extracts its candidates and keeps a copy of the frame. Errors as
    /// [`CandidateSet::extract`] (a sphere at or behind camera k's plane is one), or `k`
    /// out of range; after an error camera k gives no exact answer until its next frame.
    pub fn extract(
        &mut self,
        k: usize,
        frame: &DepthFrame,
        stamp_ns: u64,
        spheres: &[WorldSphere],
        margins_m: &[f64],
    ) -> Result<(), DepthError> {
        self.extract_with_cut(k, frame, stamp_ns, spheres, margins_m, 1.0)
    }

    /// [`MultiCandidateSet::extract`] with the extraction radius cut (see
    /// [`CandidateSet::extract_with_cut`]): for the test that shows a cut bound fails.
    #[doc(hidden)]
    pub fn extract_with_cut(
        &mut self,
        k: usize,
        frame: &DepthFrame,
        stamp_ns: u64,
        spheres: &[WorldSphere],
        margins_m: &[f64],
        cut: f64,
    ) -> Result<(), DepthError> {
        let Some(part) = self.parts.get_mut(k) else {
            return Err(DepthError::InvalidParameter {
                name: "camera",
                value: k as f64,
            });
        };
        part.state = PartState::Failed;
        part.generation = part.generation.wrapping_add(1);
        let max_points = part.front_ranges.len();
        if spheres.len() > max_points {
            return Err(DepthError::PointCount {
                count: spheres.len(),
                max: max_points,
                out_len: max_points,
            });
        }
        if frame.depth_m().len() != part.depth_m.len() {
            return Err(DepthError::FrameSize {
                frame_width: frame.width(),
                frame_height: frame.height(),
                camera_width: part.set.camera.width(),
                camera_height: part.set.camera.height(),
            });
        }
        let mut in_camera = [ControlSphere::default(); MAX_SPHERES];
        let Some(local) = in_camera.get_mut(..spheres.len()) else {
            return Err(DepthError::PointCount {
                count: spheres.len(),
                max: MAX_SPHERES,
                out_len: MAX_SPHERES,
            });
        };
        for (c, w) in local.iter_mut().zip(spheres) {
            *c = to_camera(&part.camera_from_world, w);
        }
        part.set
            .extract_with_cut(frame, stamp_ns, local, margins_m, cut)?;
        part.spare.writable(&mut part.depth_m)[..].copy_from_slice(frame.depth_m());
        part.front.clear();
        let reach_m = self.params.rho_m;
        for (i, (s, &margin)) in local.iter().zip(margins_m).enumerate() {
            let below = f64::from(s.center_in_camera_m[2]) + margin + FRONT_PAD_M;
            part.scratch.clear();
            part.set
                .front_pixels(i, below, s, s.radius_m + reach_m, &mut part.scratch);
            let start = part.front.len();
            let camera = &part.set.camera;
            // The candidates come in band order; else (never seen) sorted first.
            let fits = match part.pack.pack(&part.scratch, camera, &mut part.front) {
                Some(fits) => fits,
                None => {
                    part.front.truncate(start);
                    part.scratch.sort_unstable_by_key(|p| p.idx);
                    pack_front(&part.scratch, camera, &mut part.front)
                }
            };
            part.front_ranges[i] = if fits {
                (start, part.front.len())
            } else {
                part.front.truncate(start);
                (usize::MAX, 0)
            };
        }
        part.state = PartState::Extracted;
        Ok(())
    }

    /// Makes this set a copy of `other` (a set of the same rig and sizes) without
    /// allocating: only the cameras extracted since this set last copied them are copied,
    /// their frames shared rather than copied (this set's old frame buffers go to `other`
    /// for reuse: [`SharedFrames`]).
    pub fn copy_from(&mut self, other: &mut MultiCandidateSet) {
        self.clears = other.clears;
        for (mine, theirs) in self.parts.iter_mut().zip(&mut other.parts) {
            if mine.generation == theirs.generation && mine.state == theirs.state {
                continue;
            }
            mine.set.copy_from(&theirs.set);
            mine.front.clear();
            mine.front.extend_from_slice(&theirs.front);
            copy_same_len(&mut mine.front_ranges, &theirs.front_ranges);
            if mine.depth_m.len() == theirs.depth_m.len() {
                let old = std::mem::replace(&mut mine.depth_m, Arc::clone(&theirs.depth_m));
                theirs.spare.give_back(old);
            }
            mine.state = theirs.state;
            mine.generation = theirs.generation;
        }
    }

    /// Whether every camera with a frame accepts every sphere of `spheres` (in front of it,
    /// not absurdly far): else the kernel scans that camera scalar and
    /// [`MultiCandidateSet::evaluate`] answers [`Coverage::Invalid`].
    pub fn all_visible(&self, spheres: &[WorldSphere]) -> bool {
        self.parts
            .iter()
            .filter(|p| p.state != PartState::NoFrame)
            .all(|p| {
                spheres.iter().all(|w| {
                    sphere_in_reach(&to_camera(&p.camera_from_world, w), self.params.rho_m)
                })
            })
    }

    /// Point `index`'s result over all cameras with the spheres at `spheres` (world frame,
    /// all of them: whether each camera takes the kernel's vectorised path depends on every
    /// sphere), written into `out` when [`Coverage::Exact`]: then equal to
    /// [`crate::MultiCameraKernel::compute`] on the cameras' latest frames with the same
    /// clearing flags, except the window and blind counts (0). Allocates nothing.
    pub fn evaluate(
        &self,
        spheres: &[WorldSphere],
        index: usize,
        out: &mut MultiPointDistance,
    ) -> Coverage {
        let Some(target) = spheres.get(index) else {
            return Coverage::Incomplete;
        };
        if !self.all_visible(spheres) {
            return Coverage::Invalid;
        }
        let n = self.rig.len();
        let mut views = [ClearingFrame {
            depth_m: &[],
            clears: false,
        }; MAX_CAMERAS];
        for ((view, part), &clears) in views.iter_mut().zip(&self.parts).zip(&self.clears) {
            *view = ClearingFrame {
                depth_m: &part.depth_m,
                clears: clears && part.state != PartState::NoFrame,
            };
        }
        let ctx = ClearingContext {
            rig: &self.rig,
            frames: &views[..n],
            free_space_margin_m: self.free_space_margin_m,
            self_filter_margin_m: self.self_filter_margin_m,
        };
        let mut partial = [Partial::default(); MAX_CAMERAS];
        for (k, (part, p)) in self.parts.iter().zip(&mut partial).enumerate() {
            match part.state {
                PartState::NoFrame => continue,
                PartState::Failed => return Coverage::Incomplete,
                PartState::Extracted => {}
            }
            let s = to_camera(&part.camera_from_world, target);
            let clears_here = ctx.clears_any(k);
            let coverage = part.set.evaluate_partial(index, &s, clears_here, p);
            if coverage != Coverage::Exact {
                return coverage;
            }
            if clears_here {
                let Some(front) = part
                    .front_ranges
                    .get(index)
                    .and_then(|&(a, b)| part.front.get(a..b))
                else {
                    return Coverage::Incomplete;
                };
                let moved_m = part.set.moved_m(index, &s) + SKIP_SLACK_M;
                front_pass(&ctx, k, (&s, moved_m as f32), &self.params, front, p);
            }
        }
        *out = join_parts(&self.rig, &self.params, |k| partial[k], target);
        Coverage::Exact
    }
}

/// Most spheres of one extraction (stack scratch; the control points are at most 16).
const MAX_SPHERES: usize = 64;

/// `w` in a camera's frame, as the multi-camera kernel converts it (f64, then f32).
fn to_camera(camera_from_world: &Isometry3<f64>, w: &WorldSphere) -> ControlSphere {
    let p = camera_from_world * Point3::from(w.center_in_world_m);
    ControlSphere {
        center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
        radius_m: w.radius_m as f32,
    }
}

/// `dst` = `src` when both have the same length (buffers of one rig always do).
fn copy_same_len<T: Copy>(dst: &mut [T], src: &[T]) {
    if dst.len() == src.len() {
        dst.copy_from_slice(src);
    }
}

/// Packs `pixels` (sorted by index) into aligned segments of one row each, appended to
/// `front`; false if they do not fit its capacity.
fn pack_front(pixels: &[FrontPixel], camera: &crate::Camera, front: &mut Vec<FrontSeg>) -> bool {
    let width = camera.width() as usize;
    let mut i = 0;
    while i < pixels.len() {
        let (row, seg) = (
            pixels[i].idx as usize / width,
            pixels[i].idx as usize % width / CHUNK,
        );
        let mut b = FrontSeg {
            depth: [0.0; CHUNK],
            row: row as u16,
            seg: seg as u16,
            needs_move_m: f32::INFINITY,
        };
        while let Some(px) = pixels.get(i) {
            let (r, u) = (px.idx as usize / width, px.idx as usize % width);
            if r != row || u / CHUNK != seg {
                break;
            }
            b.depth[u % CHUNK] = px.depth_m;
            b.needs_move_m = b.needs_move_m.min(px.needs_move_m);
            i += 1;
        }
        if front.len() == front.capacity() {
            return false;
        }
        front.push(b);
    }
    true
}

/// The packing's scratch (sized for one band of [`BAND_ROWS`] rows of a camera).
#[derive(Debug, Default)]
struct PackScratch {
    /// Per (row in band, segment): index into `segs`, or `u32::MAX`.
    grid: Vec<u32>,
    /// Keys of `grid` in use.
    touched: Vec<u16>,
    segs: Vec<FrontSeg>,
    segs_per_row: usize,
}

impl PackScratch {
    fn new(width: usize) -> PackScratch {
        let segs_per_row = width.div_ceil(CHUNK);
        let n = BAND_ROWS * segs_per_row;
        PackScratch {
            grid: vec![u32::MAX; n],
            touched: Vec::with_capacity(n),
            segs: Vec::with_capacity(n),
            segs_per_row,
        }
    }

    /// [`pack_front`] without the sort: `pixels` in band order (bands of [`BAND_ROWS`] rows
    /// non-decreasing, as a point's candidate blocks are), each band's pixels put straight
    /// into their segments and the segments appended in scan order. `None` (nothing
    /// appended that counts: the caller truncates) if the bands are not in order.
    fn pack(
        &mut self,
        pixels: &[FrontPixel],
        camera: &crate::Camera,
        front: &mut Vec<FrontSeg>,
    ) -> Option<bool> {
        let width = camera.width() as usize;
        if self.segs_per_row != width.div_ceil(CHUNK) {
            return None; // a set without scratch (a clone)
        }
        let mut i = 0;
        while let Some(first) = pixels.get(i) {
            let band = first.idx as usize / width / BAND_ROWS;
            let (ordered, next) = self.fill_band(&pixels[i..], width, band);
            i += next;
            let fits = self.flush(front);
            if !ordered {
                return None;
            }
            if !fits {
                return Some(false);
            }
        }
        Some(true)
    }

    /// Puts the leading pixels of `pixels` that lie in `band` into segments; returns whether
    /// the pixel after them lies in a later band (or there is none) and how many it took.
    fn fill_band(&mut self, pixels: &[FrontPixel], width: usize, band: usize) -> (bool, usize) {
        let row0 = band * BAND_ROWS;
        for (n, px) in pixels.iter().enumerate() {
            let (row, u) = (px.idx as usize / width, px.idx as usize % width);
            if row / BAND_ROWS != band {
                return (row / BAND_ROWS > band, n);
            }
            let key = (row - row0) * self.segs_per_row + u / CHUNK;
            let Some(slot) = self.grid.get_mut(key) else {
                return (false, n);
            };
            if *slot == u32::MAX {
                if self.segs.len() == self.segs.capacity() {
                    return (false, n);
                }
                *slot = self.segs.len() as u32;
                self.touched.push(key as u16);
                self.segs.push(FrontSeg {
                    depth: [0.0; CHUNK],
                    row: row as u16,
                    seg: (u / CHUNK) as u16,
                    needs_move_m: f32::INFINITY,
                });
            }
            if let Some(b) = self.segs.get_mut(*slot as usize) {
                b.depth[u % CHUNK] = px.depth_m;
                b.needs_move_m = b.needs_move_m.min(px.needs_move_m);
            }
        }
        (true, pixels.len())
    }

    /// Appends the band's segments to `front` in scan order and empties the scratch; false
    /// if they did not all fit its capacity.
    fn flush(&mut self, front: &mut Vec<FrontSeg>) -> bool {
        self.touched.sort_unstable();
        let mut fits = true;
        for &key in &self.touched {
            if let Some(slot) = self.grid.get_mut(usize::from(key)) {
                if let Some(b) = self.segs.get(*slot as usize) {
                    fits &= front.len() < front.capacity();
                    if fits {
                        front.push(*b);
                    }
                }
                *slot = u32::MAX;
            }
        }
        self.touched.clear();
        self.segs.clear();
        fits
    }
}

/// The kernel's front pass (`multi::scan_front`) over a point's front segments (scan order),
/// added to `part` (camera k's pass over the pixels behind `s`) as the kernel adds it: each
/// segment through the kernel's own [`add_segment`], lanes reduced per band of
/// [`FRONT_BAND_ROWS`] rows and the bands merged in order, so the same sums and minimum (a
/// pixel that is not a candidate, or a segment or band skipped, adds exactly nothing there
/// too). Segments needing a larger move than `moved_m` (metres, with slack) hold nothing in
/// reach and are skipped.
fn front_pass(
    ctx: &ClearingContext<'_>,
    k: usize,
    (s, moved_m): (&ControlSphere, f32),
    params: &RepulsionParams,
    front: &[FrontSeg],
    part: &mut Partial,
) {
    let camera = ctx.rig.camera(k);
    let plan = FrontPlan::new(camera, params, s);
    let (rx, ry) = camera.ray_factors();
    let width = camera.width() as usize;
    let mut total = FrontPart::default();
    let mut acc = FrontLanes::new();
    let mut band = usize::MAX;
    for b in front {
        if !(b.needs_move_m < moved_m) {
            continue;
        }
        let (row, seg) = (usize::from(b.row), usize::from(b.seg));
        if row / FRONT_BAND_ROWS != band {
            if band != usize::MAX {
                total.merge(&acc.reduce());
                acc = FrontLanes::new();
            }
            band = row / FRONT_BAND_ROWS;
        }
        let u0 = seg * CHUNK;
        let mut xs = [0.0f32; CHUNK];
        let lanes = rx.get(u0..).map_or(&[][..], |r| &r[..r.len().min(CHUNK)]);
        xs[..lanes.len()].copy_from_slice(lanes);
        let first_idx = (row * width + u0) as u32;
        let y = ry.get(row).copied().unwrap_or(0.0);
        add_segment(&mut acc, ctx, k, &plan, (&b.depth, &xs, y), first_idx);
    }
    if band != usize::MAX {
        total.merge(&acc.reduce());
    }
    add_front(part, &total, s);
}

impl CandidateSet {
    /// Makes this set a copy of `other` (same camera and sizes) without allocating.
    fn copy_from(&mut self, other: &CandidateSet) {
        self.stamp_ns = other.stamp_ns;
        copy_same_len(&mut self.points, &other.points);
        self.count = other.count;
        self.blocks.slots.clone_from(&other.blocks.slots);
        self.blocks.meta.clone_from(&other.blocks.meta);
        self.blocks.pixel_idx.clone_from(&other.blocks.pixel_idx);
        copy_same_len(&mut self.blind, &other.blind);
        self.segments_per_row = other.segments_per_row;
        copy_same_len(&mut self.keys, &other.keys);
        self.prefix_rows = other.prefix_rows;
    }

    /// How far, metres, `current` is from point `index`'s capture-time centre (∞ if the
    /// point was not extracted).
    fn moved_m(&self, index: usize, current: &ControlSphere) -> f64 {
        self.points[..self.count]
            .get(index)
            .map_or(f64::INFINITY, |e| {
                let (c, p0) = (current.center_in_camera_m, e.at_capture.center_in_camera_m);
                (0..3)
                    .map(|k| (f64::from(c[k]) - f64::from(p0[k])).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
    }

    /// Appends point `index`'s candidates with a depth below `below_m` (unordered), each
    /// with the move it needs from `at_capture` to come within `in_range_m` (r + ρ).
    fn front_pixels(
        &self,
        index: usize,
        below_m: f64,
        at_capture: &ControlSphere,
        in_range_m: f32,
        front: &mut Vec<FrontPixel>,
    ) {
        let Some(e) = self.points[..self.count].get(index) else {
            return;
        };
        let range = e.blocks.0..e.blocks.1;
        for (slots, idx) in self.blocks.slots[range.clone()]
            .iter()
            .zip(&self.blocks.pixel_idx[range])
        {
            #[allow(clippy::needless_range_loop)] // lane l of the slots and the indices
            for l in 0..LANES {
                let d = slots.depth[l];
                // Empty slots hold depth FAR_M. (Room for every slot in a set built by `new`.)
                if d > 0.0 && d < FAR_M && f64::from(d) < below_m {
                    let ray = [slots.x[l], slots.y[l], 1.0];
                    let needs = shadow_ray_distance(at_capture.center_in_camera_m, ray, d);
                    front.push(FrontPixel {
                        idx: idx[l],
                        depth_m: d,
                        needs_move_m: needs - in_range_m,
                    });
                }
            }
        }
    }

    /// Camera k's part of the several-camera result for point `index` at `current`: the
    /// single-camera kernel's result and direction sum over the candidates, or with
    /// `behind_only` over those behind the centre (d_O ≥ d_P′), as the kernel's behind pass
    /// (window and blind counts 0). Checks as [`CandidateSet::evaluate`].
    fn evaluate_partial(
        &self,
        index: usize,
        current: &ControlSphere,
        behind_only: bool,
        part: &mut Partial,
    ) -> Coverage {
        let (e, moved2) = match self.covered(index, current) {
            Ok(covered) => covered,
            Err(coverage) => return coverage,
        };
        let mut plan = SpherePlan::new(&self.camera, &self.params, current);
        if behind_only {
            // As the kernel's behind pass: the largest f32 below d_P > 0.
            let z = current.center_in_camera_m[2];
            plan.k.depth_floor = f32::from_bits(z.to_bits() - 1);
        }
        let acc = self.scan_point(e, &plan, moved2);
        *part = Partial {
            d: self.finish_point(e, current, &acc),
            sum: acc.direction_sum(),
        };
        Coverage::Exact
    }
}

/// Distance, metres, from `p` to the shadow ray {a·t : t ≥ d} (camera frame, `f32`: the
/// evaluation's slack covers its rounding).
fn shadow_ray_distance(p: [f32; 3], a: [f32; 3], d: f32) -> f32 {
    let aa = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
    let t = (p[0] * a[0] + p[1] * a[1] + p[2] * a[2]) / aa;
    let t = if t > d { t } else { d };
    dist2([a[0] * t, a[1] * t, a[2] * t], p).sqrt()
}

/// Most frame buffers a camera keeps for reuse (the packages in flight hold the others).
const MAX_SPARE_FRAMES: usize = 16;

/// A camera's frame buffers for reuse. A set's frame copy is shared (`Arc`) with every
/// package copied from the set since the frame came, so a copy into a package moves no
/// pixels (a frame is 1.2 MB); a package's previous buffer comes back here. A new frame is
/// written into a buffer no package holds any more (`Arc::get_mut`): the current one, or a
/// spare. Only while the packages in flight grow (the first frames) is a buffer allocated;
/// a buffer is never written while shared, and a package is never dropped per frame.
#[derive(Debug, Default)]
struct SharedFrames {
    spare: Vec<Arc<Vec<f32>>>,
}

impl SharedFrames {
    fn new() -> SharedFrames {
        SharedFrames {
            spare: Vec::with_capacity(MAX_SPARE_FRAMES),
        }
    }

    /// `current` made writable: itself if no package shares it, else swapped with a spare
    /// no package holds (it goes to the spares), else a new buffer of the same size.
    fn writable<'a>(&mut self, current: &'a mut Arc<Vec<f32>>) -> &'a mut Vec<f32> {
        if Arc::get_mut(current).is_none() {
            let free = self.spare.iter().position(|b| Arc::strong_count(b) == 1);
            let fresh = match free {
                Some(at) => self.spare.swap_remove(at),
                None => Arc::new(vec![REMOVED_M; current.len()]),
            };
            let shared = std::mem::replace(current, fresh);
            self.give_back(shared);
        }
        Arc::make_mut(current)
    }

    /// Keeps `buffer` for reuse, once: a buffer already kept (another holder's reference to
    /// it) is only released here, which frees nothing since the kept one remains; dropped
    /// if there are already [`MAX_SPARE_FRAMES`].
    fn give_back(&mut self, buffer: Arc<Vec<f32>>) {
        let kept = self.spare.iter().any(|b| Arc::ptr_eq(b, &buffer));
        if !kept && self.spare.len() < self.spare.capacity() {
            self.spare.push(buffer);
        }
    }
}
