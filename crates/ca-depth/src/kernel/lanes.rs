//! The kernel's inner loops (see the module doc of [`super`]): the per-row culling keys, the
//! distance pass over lane blocks, the held blocks and the weight pass, and their constants.

use std::ops::Range;

/// Pixels processed together in the inner loop (one or two SIMD registers).
pub(super) const LANES: usize = 8;

/// Pixels per culling segment of a row (a multiple of `LANES`): a segment whose nearest
/// depth lies behind a sphere's ball is skipped. Coarser than a lane block, so the pass
/// that finds the nearest depths costs little more than reading the rows.
pub(super) const CULL_PX: usize = 4 * LANES;

/// Depth, metres, given to invalid pixels inside the kernel: farther than any valid depth
/// (u16 millimetres top out at 65.5 m) and than any sphere the kernel can see in range.
pub(super) const FAR_M: f32 = 1.0e6;

/// min without NaN handling (compiles to one SIMD instruction).
#[inline(always)]
pub(super) fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// max without NaN handling (compiles to one SIMD instruction).
#[inline(always)]
pub(super) fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Into `cull[1 + i]` the nearest valid depth key ([`depth_key`]) of the aligned segment i
/// of [`CULL_PX`] pixels of `row` (`u32::MAX` if none), for i in `segments`; into `cull[0]`
/// the least of those. Integer minima are associative, so the compiler vectorises each
/// segment's reduction.
pub(super) fn block_mins(row: &[f32], cull: &mut [u32], segments: Range<usize>) {
    let Some((row_min, mins)) = cull.split_first_mut() else {
        return;
    };
    let mut least = u32::MAX;
    let chunks = mins.iter_mut().zip(row.chunks(CULL_PX));
    for (m, segment) in chunks.skip(segments.start).take(segments.len()) {
        *m = segment
            .iter()
            .fold(u32::MAX, |acc, &d| acc.min(depth_key(d)));
        least = least.min(*m);
    }
    *row_min = least;
}

/// One culling segment's pixels without a depth reading ("blind": 0, negative or NaN; a
/// filter's removed pixel, +∞, is seen), for the blind share of a sphere's window.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct BlindSegment {
    /// Bit i: pixel i of the segment is blind.
    mask: u32,
    /// Blind pixels in the row's earlier segments of the culling region.
    before: u32,
}

// A segment's pixels are the bits of one `u32` mask.
const _: () = assert!(CULL_PX == u32::BITS as usize);

/// Into `blind[i]` the blind pixels of segment i of `row` ([`BlindSegment`]), for i in
/// `segments` (the culling region, as for [`block_mins`]).
pub(super) fn blind_masks(row: &[f32], blind: &mut [BlindSegment], segments: Range<usize>) {
    let mut before = 0u32;
    let chunks = blind.iter_mut().zip(row.chunks(CULL_PX));
    for (b, segment) in chunks.skip(segments.start).take(segments.len()) {
        let mask = segment
            .iter()
            .enumerate()
            .fold(0u32, |m, (i, &d)| m | (u32::from(!(d > 0.0)) << i));
        *b = BlindSegment { mask, before };
        before = before.wrapping_add(mask.count_ones());
    }
}

/// Blind pixels of columns `u0..=u1` of a row whose segments are `blind` (filled by
/// [`blind_masks`] over a region holding those columns): whole segments from the running
/// counts, the two end segments from their masks. O(1) per row.
pub(super) fn blind_in_span(blind: &[BlindSegment], u0: usize, u1: usize) -> u32 {
    let (s0, s1) = (u0 / CULL_PX, u1 / CULL_PX);
    let (Some(first), Some(last)) = (blind.get(s0), blind.get(s1)) else {
        return 0;
    };
    let from = u32::MAX << (u0 % CULL_PX);
    let upto = u32::MAX >> (CULL_PX - 1 - u1 % CULL_PX);
    if s0 == s1 {
        return (first.mask & from & upto).count_ones();
    }
    let second = blind.get(s0 + 1).map_or(0, |b| b.before);
    (first.mask & from).count_ones()
        + last.before.wrapping_sub(second)
        + (last.mask & upto).count_ones()
}

/// An order-preserving integer key of a depth for culling: for positive finite depths
/// a < b ⇔ key(a) < key(b) (IEEE bit patterns of positive floats are ordered like integers);
/// 0, negative depths and NaN map above every finite positive depth, +∞ to the key of
/// `f32::MAX`. So "no valid depth ≤ far" ⇔ min key > key(far), for any far > 0.
#[inline(always)]
pub(super) fn depth_key(d: f32) -> u32 {
    d.to_bits().wrapping_sub(1)
}

/// Per-sphere constants of the inner loop.
#[derive(Debug, Clone, Copy)]
pub(super) struct Consts {
    pub(super) px: f32,
    pub(super) py: f32,
    pub(super) pz: f32,
    pub(super) reach2: f32,
    /// The exponent (2·dist/ρ − 1)·α of the weight, pre-multiplied by log2 e, as a function
    /// of ‖D‖ with dist = max(‖D‖ − r, 0): max(‖D‖·e_slope + e_at_centre, e_floor), where
    /// e_floor is its value at dist = 0, floored at −126 (the range of `exp2_approx`).
    pub(super) e_slope: f32,
    pub(super) e_at_centre: f32,
    pub(super) e_floor: f32,
    /// Key ([`depth_key`]) of d_P + r + ρ: segments whose nearest depth exceeds it are skipped.
    pub(super) far_cull_key: u32,
    /// Pixels count only if their depth exceeds this, metres: 0 (every valid pixel), or for
    /// the several-camera kernel's pass over the pixels behind P the largest `f32` below d_P
    /// (d > it ⇔ d ≥ d_P).
    pub(super) depth_floor: f32,
}

impl Consts {
    /// A placeholder, overwritten before use.
    pub(super) const EMPTY: Consts = Consts {
        px: 0.0,
        py: 0.0,
        pz: 1.0,
        reach2: 0.0,
        e_slope: 0.0,
        e_at_centre: 0.0,
        e_floor: 0.0,
        far_cull_key: 0,
        depth_floor: 0.0,
    };

    pub(super) fn new(p: [f32; 3], r: f32, rho: f32, alpha: f32) -> Consts {
        let reach = r + rho;
        let e_slope = 2.0 * alpha / rho * std::f32::consts::LOG2_E;
        let e_offset = -alpha * std::f32::consts::LOG2_E;
        Consts {
            px: p[0],
            py: p[1],
            pz: p[2],
            reach2: reach * reach,
            e_slope,
            e_at_centre: e_offset - r * e_slope,
            e_floor: fmax(e_offset, -126.0),
            far_cull_key: depth_key(p[2] + reach),
            depth_floor: 0.0,
        }
    }
}

/// Per-lane running state; reduced once per sphere.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneAcc {
    pub(super) min_d2: [f32; LANES],
    pub(super) min_idx: [u32; LANES],
    pub(super) sx: [f32; LANES],
    pub(super) sy: [f32; LANES],
    pub(super) sz: [f32; LANES],
    pub(super) count: [u32; LANES],
    /// Pixels of the sphere's window (its scanned spans) and the blind ones among them.
    pub(super) window: u32,
    pub(super) blind: u32,
}

impl LaneAcc {
    pub(super) fn new() -> LaneAcc {
        LaneAcc {
            min_d2: [f32::INFINITY; LANES],
            min_idx: [u32::MAX; LANES],
            sx: [0.0; LANES],
            sy: [0.0; LANES],
            sz: [0.0; LANES],
            count: [0; LANES],
            window: 0,
            blind: 0,
        }
    }

    /// The lanes' direction sums added up in lane order (as the kernel's result does).
    pub(super) fn direction_sum(&self) -> [f32; 3] {
        let mut sum = [0.0f32; 3];
        for l in 0..LANES {
            sum[0] += self.sx[l];
            sum[1] += self.sy[l];
            sum[2] += self.sz[l];
        }
        sum
    }

    /// Folds `other` in, lane by lane (minimum with the lower index on ties, sums).
    pub(super) fn merge(&mut self, other: &LaneAcc) {
        for l in 0..LANES {
            let (d, i) = (other.min_d2[l], other.min_idx[l]);
            if d < self.min_d2[l] || (d == self.min_d2[l] && i < self.min_idx[l]) {
                self.min_d2[l] = d;
                self.min_idx[l] = i;
            }
            self.sx[l] += other.sx[l];
            self.sy[l] += other.sy[l];
            self.sz[l] += other.sz[l];
            self.count[l] += other.count[l];
        }
        self.window = self.window.wrapping_add(other.window);
        self.blind = self.blind.wrapping_add(other.blind);
    }
}

/// 2^t for t ≥ −126 (the caller keeps it there), relative error < 5e-6; above 126 (also
/// +∞) it is clamped to 126. Branch-free and vectorisable.
#[inline(always)]
pub(super) fn exp2_approx(t: f32) -> f32 {
    let t = if t < 126.0 { t } else { 126.0 };
    // Round to nearest with the 1.5·2²³ trick: the integer lands in the low mantissa bits,
    // so no (scalar, saturating) float-to-int cast is needed.
    const MAGIC: f32 = 12_582_912.0;
    let y = t + MAGIC;
    let n = y - MAGIC; // round(t), exactly
                       // round(t) as two's complement:
    let n_bits = y.to_bits().wrapping_sub(MAGIC.to_bits());
    let f = t - n; // |f| ≤ 1/2
                   // 2^f by a degree-4 polynomial fitted for least relative error on [−1/2, 1/2]: < 2.7e-6
                   // in f32 (only weights of the direction sum use it; the magnitude uses `f32::exp`).
    let p = 0.999_999_3
        + f * (0.693_121_8 + f * (0.240_247_44 + f * (0.055_917_86 + f * 0.009_570_101)));
    p * f32::from_bits(n_bits.wrapping_add(127) << 23)
}

/// Blocks held back for the weight pass (a power of two): filled branch-free by the
/// distance pass, weighed `PENDING` at a time in one straight loop, so the long
/// sqrt–exp–division chains of successive blocks overlap instead of waiting on a
/// data-dependent branch per block.
const PENDING: usize = 16;

/// Lane blocks per culling segment.
const SEGMENT_BLOCKS: usize = CULL_PX / LANES;

/// A lane block with at least one pixel in range: D per lane and d² (∞ out of range).
#[derive(Debug, Clone, Copy)]
struct InRange {
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    d2m: [f32; LANES],
}

/// The blocks awaiting their weights, in scan order.
pub(super) struct Held {
    blocks: [InRange; PENDING],
    len: usize,
}

impl Held {
    pub(super) fn new() -> Held {
        let zero = [0.0; LANES];
        Held {
            blocks: [InRange {
                dx: zero,
                dy: zero,
                dz: zero,
                d2m: [f32::INFINITY; LANES],
            }; PENDING],
            len: 0,
        }
    }

    /// Writes `block` into the next slot and keeps it if `keep`; weighs the whole buffer
    /// into `acc` once it is full.
    #[inline(always)]
    fn push(&mut self, block: InRange, keep: bool, acc: &mut LaneAcc, k: &Consts) {
        self.blocks[self.len % PENDING] = block;
        self.len += usize::from(keep);
        if self.len == PENDING {
            weigh_blocks(acc, &self.blocks, k);
            self.len = 0;
        }
    }

    /// Weighs the blocks still held into `acc`.
    pub(super) fn flush(&mut self, acc: &mut LaneAcc, k: &Consts) {
        weigh_blocks(acc, &self.blocks[..self.len.min(PENDING)], k);
        self.len = 0;
    }
}

/// One image row as the scan sees it: its depths and ray factors, the linear index of its
/// first pixel and the nearest-depth keys of its segments.
pub(super) struct RowView<'a> {
    pub(super) depth: &'a [f32],
    pub(super) xs: &'a [f32],
    pub(super) yf: f32,
    pub(super) first_idx: u32,
    pub(super) segment_keys: &'a [u32],
}

/// Scans lane blocks `blocks.0..=blocks.1` of `row` (the span's pixels lie in them; the
/// other pixels of those blocks are outside the span, hence out of range: harmless).
/// Segments lying wholly behind the ball are skipped with one comparison each. A block
/// running past the row's end is padded with invalid pixels (depth 0), never counted.
#[inline(always)]
pub(super) fn scan_row(
    acc: &mut LaneAcc,
    held: &mut Held,
    row: &RowView,
    blocks: (usize, usize),
    k: &Consts,
) {
    let (mut b, last) = blocks;
    let n = row.depth.len().min(row.xs.len());
    while b <= last {
        let segment = b / SEGMENT_BLOCKS;
        let end = ((segment + 1) * SEGMENT_BLOCKS).min(last + 1);
        let nearest = row.segment_keys.get(segment).copied().unwrap_or(0);
        if nearest <= k.far_cull_key {
            let (start, stop) = ((b * LANES).min(n), (end * LANES).min(n));
            let (ds, xs) = (&row.depth[start..stop], &row.xs[start..stop]);
            let (mut ds, mut xs) = (ds.chunks_exact(LANES), xs.chunks_exact(LANES));
            let mut idx = row.first_idx.wrapping_add(start as u32);
            for (d, x) in (&mut ds).zip(&mut xs) {
                let (Ok(d), Ok(x)) = (d.try_into(), x.try_into()) else {
                    continue; // unreachable: exact chunks of LANES
                };
                scan_block(acc, held, (d, x, row.yf), idx, k);
                idx = idx.wrapping_add(LANES as u32);
            }
            let (d_tail, x_tail) = (ds.remainder(), xs.remainder());
            if !d_tail.is_empty() {
                let (d, x) = (padded(d_tail), padded(x_tail));
                scan_block(acc, held, (&d, &x, row.yf), idx, k);
            }
        }
        b = end;
    }
}

/// The distance pass over one lane block (depths, x ray factors, the row's y ray factor;
/// its first pixel at linear index `idx`): minimum, its index and the count, then the
/// block joins the held ones if any pixel is in range.
#[inline(always)]
pub(super) fn scan_block(
    acc: &mut LaneAcc,
    held: &mut Held,
    pixels: (&[f32; LANES], &[f32; LANES], f32),
    idx: u32,
    k: &Consts,
) {
    let (d, x, yf) = pixels;
    let mut dx = [0.0f32; LANES];
    let mut dy = [0.0f32; LANES];
    let mut dz = [0.0f32; LANES];
    let mut d2m = [f32::INFINITY; LANES];
    let mut inside = [false; LANES];
    // Selects rather than branches, so this loop vectorises. Invalid pixels (0, negative,
    // NaN, ±inf) are moved to a finite far depth, where they are out of range for any
    // sphere the kernel accepts, so no separate validity mask is needed.
    for l in 0..LANES {
        let d = fmin(if d[l] > k.depth_floor { d[l] } else { FAR_M }, FAR_M);
        let de = fmax(d, k.pz); // the occlusion rule
        dx[l] = x[l] * de - k.px;
        dy[l] = yf * de - k.py;
        dz[l] = de - k.pz;
        let d2 = dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l];
        inside[l] = d2 < k.reach2;
        d2m[l] = if inside[l] { d2 } else { f32::INFINITY };
    }
    for (l, &d2) in d2m.iter().enumerate() {
        acc.count[l] = acc.count[l].wrapping_add(u32::from(inside[l]));
        let better = d2 < acc.min_d2[l];
        acc.min_d2[l] = fmin(d2, acc.min_d2[l]);
        acc.min_idx[l] = if better {
            idx.wrapping_add(l as u32)
        } else {
            acc.min_idx[l]
        };
    }
    // An OR over the lanes' flags: one mask test, no shuffles.
    let keep = inside.iter().fold(false, |any, &i| any | i);
    held.push(InRange { dx, dy, dz, d2m }, keep, acc, k);
}

/// Eight pixels gathered from anywhere in the image, one per lane, for the per-cycle
/// evaluation (`super::candidates`): slot l holds a pixel whose column is ≡ l (mod
/// [`LANES`]), so it meets the same lane accumulator as in the kernel's scan.
#[derive(Debug, Clone, Copy)]
pub(super) struct Slots {
    /// Depths: a candidate's, valid (0 < d < [`FAR_M`]), or `FAR_M` in an empty slot (out
    /// of range for every sphere), so the pass without a depth floor needs no validity select.
    pub(super) depth: [f32; LANES],
    /// x and y ray factors of each slot's pixel.
    pub(super) x: [f32; LANES],
    pub(super) y: [f32; LANES],
}

/// The per-pixel evaluation of the per-cycle path: [`scan_block`]'s distance pass, with the
/// same arithmetic, on [`Slots`] (a y factor per lane instead of per block): minimum, count,
/// then the block joins the held ones if any pixel is in range. Bit for bit the kernel's
/// per-pixel values, so lane sums built in the kernel's order equal the kernel's. The
/// minimum's index is the block's `ordinal` (the caller maps it back to the pixel:
/// ordinals grow with each lane's pixel indices). The one place a per-pixel rule (e.g. a
/// clearing rule) would go. (Kept in one body: returning the per-lane values from a
/// helper instead made the per-cycle bench 2× slower.)
#[inline(always)]
pub(super) fn scan_slots<const FLOORED: bool>(
    acc: &mut LaneAcc,
    held: &mut Held,
    s: &Slots,
    ordinal: u32,
    k: &Consts,
) {
    let mut dx = [0.0f32; LANES];
    let mut dy = [0.0f32; LANES];
    let mut dz = [0.0f32; LANES];
    let mut d2m = [f32::INFINITY; LANES];
    let mut inside = [false; LANES];
    for l in 0..LANES {
        // At or below the floor counts as invalid (d_P for the behind pass). Without a
        // floor no select is needed: slots hold valid depths or FAR_M (empty).
        let d = if FLOORED {
            let seen = s.depth[l] > k.depth_floor;
            fmin(if seen { s.depth[l] } else { FAR_M }, FAR_M)
        } else {
            s.depth[l]
        };
        let de = fmax(d, k.pz);
        dx[l] = s.x[l] * de - k.px;
        dy[l] = s.y[l] * de - k.py;
        dz[l] = de - k.pz;
        let d2 = dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l];
        inside[l] = d2 < k.reach2;
        d2m[l] = if inside[l] { d2 } else { f32::INFINITY };
    }
    for (l, &d2) in d2m.iter().enumerate() {
        acc.count[l] = acc.count[l].wrapping_add(u32::from(inside[l]));
        let better = d2 < acc.min_d2[l];
        acc.min_d2[l] = fmin(d2, acc.min_d2[l]);
        acc.min_idx[l] = if better { ordinal } else { acc.min_idx[l] };
    }
    let keep = inside.iter().fold(false, |any, &i| any | i);
    held.push(InRange { dx, dy, dz, d2m }, keep, acc, k);
}

/// Up to `LANES` values padded with zeros to `LANES`.
fn padded(values: &[f32]) -> [f32; LANES] {
    let mut out = [0.0; LANES];
    let n = values.len().min(LANES);
    out[..n].copy_from_slice(&values[..n]);
    out
}

/// The weight pass: adds each in-range pixel's unit direction −D/‖D‖ weighted by
/// v(dist)/v_max = 1/(1 + e^…), with one division and no selects: out-of-range lanes carry
/// d² = ∞, so n = ∞ and their weight is 1/∞ = 0 (D is finite); D = 0 gives n = 1e-20 and
/// contributes 0.
#[inline(always)]
fn weigh_blocks(acc: &mut LaneAcc, blocks: &[InRange], k: &Consts) {
    for b in blocks {
        for l in 0..LANES {
            let n = fmax(b.d2m[l].sqrt(), 1e-20);
            let e = fmax(n * k.e_slope + k.e_at_centre, k.e_floor);
            let wn = 1.0 / ((1.0 + exp2_approx(e)) * n);
            acc.sx[l] -= wn * b.dx[l];
            acc.sy[l] -= wn * b.dy[l];
            acc.sz[l] -= wn * b.dz[l];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blind count of every span of a row with a mixed pattern equals a direct count.
    #[test]
    fn blind_in_span_matches_a_direct_count() {
        let row: Vec<f32> = (0..101)
            .map(|i| match i % 7 {
                0 | 3 => 0.0,
                5 => f32::NAN,
                6 => f32::INFINITY,
                _ => 1.5,
            })
            .collect();
        let segments = row.len().div_ceil(CULL_PX);
        let mut blind = vec![BlindSegment::default(); segments];
        blind_masks(&row, &mut blind, 0..segments);
        for u0 in 0..row.len() {
            for u1 in u0..row.len() {
                let direct = row[u0..=u1].iter().filter(|d| !(**d > 0.0)).count() as u32;
                assert_eq!(blind_in_span(&blind, u0, u1), direct, "{u0}..={u1}");
            }
        }
    }

    #[test]
    fn exp2_approx_is_accurate() {
        for i in -2000..=2000 {
            let t = i as f32 * 0.01;
            let want = f64::from(t).exp2();
            let got = f64::from(exp2_approx(t));
            assert!(((got - want) / want).abs() < 5e-6, "2^{t}: {got} vs {want}");
        }
        assert!(exp2_approx(-126.0) > 0.0);
        assert!(exp2_approx(1e9).is_finite() && exp2_approx(f32::INFINITY).is_finite());
    }
}
