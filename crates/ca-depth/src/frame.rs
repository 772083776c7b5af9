//! Depth frames: `f32` metres, planar z, row-major, 0.0 = invalid (SPEC §2).

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;

use crate::error::DepthError;

/// A depth image in metres (planar z, camera optical frame). Invalid pixels are 0.0; the
/// constructors turn NaN, ±inf and non-positive values into 0.0, so every pixel of a
/// frame built by them is either 0.0 or a finite positive depth.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    width: u32,
    height: u32,
    depth_m: Vec<f32>,
}

fn sanitize(d: f32) -> f32 {
    if d > 0.0 && d.is_finite() {
        d
    } else {
        0.0
    }
}

fn check_len(width: u32, height: u32, actual: usize) -> Result<(), DepthError> {
    let expected = width as usize * height as usize;
    if actual == expected {
        Ok(())
    } else {
        Err(DepthError::BufferSize {
            width,
            height,
            expected,
            actual,
        })
    }
}

impl DepthFrame {
    /// A frame with every pixel invalid.
    pub fn new(width: u32, height: u32) -> DepthFrame {
        DepthFrame {
            width,
            height,
            depth_m: vec![0.0; width as usize * height as usize],
        }
    }

    /// From 16-bit millimetres (ROS `16UC1`), row-major, 0 = invalid.
    pub fn from_mm_u16(width: u32, height: u32, mm: &[u16]) -> Result<DepthFrame, DepthError> {
        check_len(width, height, mm.len())?;
        Ok(DepthFrame {
            width,
            height,
            depth_m: mm.iter().map(|&v| f32::from(v) * 1e-3).collect(),
        })
    }

    /// From `f32` metres (ROS `32FC1`), row-major; NaN, ±inf and values ≤ 0 become invalid.
    pub fn from_m_f32(width: u32, height: u32, m: &[f32]) -> Result<DepthFrame, DepthError> {
        check_len(width, height, m.len())?;
        Ok(DepthFrame {
            width,
            height,
            depth_m: m.iter().map(|&d| sanitize(d)).collect(),
        })
    }

    /// From raw little- or big-endian bytes of a ROS image: `16UC1` (mm) or `32FC1` (m).
    /// `bytes_per_pixel` is 2 or 4; `step` is the row length in bytes.
    pub fn from_raw_bytes(
        width: u32,
        height: u32,
        step: usize,
        bytes_per_pixel: usize,
        big_endian: bool,
        data: &[u8],
    ) -> Result<DepthFrame, DepthError> {
        let w = width as usize;
        let row_bytes = w.saturating_mul(bytes_per_pixel);
        let bad_bpp = bytes_per_pixel != 2 && bytes_per_pixel != 4;
        // Saturating: a crafted step or size must give this error, not an overflow.
        let needed = step.saturating_mul(height as usize);
        if bad_bpp || step < row_bytes || data.len() < needed {
            return Err(DepthError::BufferSize {
                width,
                height,
                expected: step.max(row_bytes).saturating_mul(height as usize),
                actual: data.len(),
            });
        }
        let mut frame = DepthFrame::new(width, height);
        for (v, out_row) in frame.depth_m.chunks_exact_mut(w.max(1)).enumerate() {
            let row = &data[v * step..v * step + row_bytes];
            for (out, px) in out_row.iter_mut().zip(row.chunks_exact(bytes_per_pixel)) {
                *out = match (bytes_per_pixel, big_endian) {
                    (2, false) => f32::from(u16::from_le_bytes([px[0], px[1]])) * 1e-3,
                    (2, true) => f32::from(u16::from_be_bytes([px[0], px[1]])) * 1e-3,
                    (_, false) => sanitize(f32::from_le_bytes([px[0], px[1], px[2], px[3]])),
                    (_, true) => sanitize(f32::from_be_bytes([px[0], px[1], px[2], px[3]])),
                };
            }
        }
        Ok(frame)
    }

    /// Loads a 16-bit greyscale PNG in millimetres (0 = invalid). Any other colour type or
    /// bit depth is an error, and so is a header claiming more than [`MAX_FRAME_PIXELS`]
    /// pixels (checked before anything is allocated for the image).
    pub fn load_png_mm(path: &Path) -> Result<DepthFrame, DepthError> {
        Self::load_png(path, None)
    }

    /// [`DepthFrame::load_png_mm`] for a camera of `width × height`: a PNG of any other size
    /// is a [`DepthError::FrameSize`] error, found from its header before the image is
    /// decoded or any buffer for it allocated.
    pub fn load_png_mm_sized(
        path: &Path,
        width: u32,
        height: u32,
    ) -> Result<DepthFrame, DepthError> {
        Self::load_png(path, Some((width, height)))
    }

    fn load_png(path: &Path, expected: Option<(u32, u32)>) -> Result<DepthFrame, DepthError> {
        let file = File::open(path).map_err(|source| DepthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let decode_err = |source| DepthError::PngDecode {
            path: path.to_path_buf(),
            source,
        };
        let mut decoder = png::Decoder::new(BufReader::new(file));
        decoder.set_transformations(png::Transformations::IDENTITY);
        let mut reader = decoder.read_info().map_err(decode_err)?;
        let (color, depth, width, height) = {
            let info = reader.info();
            (info.color_type, info.bit_depth, info.width, info.height)
        };
        check_png_size(path, width, height, expected)?;
        if color != png::ColorType::Grayscale || depth != png::BitDepth::Sixteen {
            return Err(DepthError::PngFormat {
                path: path.to_path_buf(),
                color_type: format!("{color:?}"),
                bit_depth: depth as u8,
            });
        }
        let mut buf = vec![0u8; reader.output_buffer_size()];
        let out = reader.next_frame(&mut buf).map_err(decode_err)?;
        let (width, height) = (out.width, out.height);
        let data = &buf[..out.buffer_size()];
        DepthFrame::from_raw_bytes(width, height, out.line_size, 2, true, data)
    }

    /// Saves as a 16-bit greyscale PNG in millimetres (see [`DepthFrame::write_mm_u16`]).
    pub fn save_png_mm(&self, path: &Path) -> Result<(), DepthError> {
        let file = File::create(path).map_err(|source| DepthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let encode_err = |source| DepthError::PngEncode {
            path: path.to_path_buf(),
            source,
        };
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Sixteen);
        encoder.set_compression(png::Compression::Best);
        let mut writer = encoder.write_header().map_err(encode_err)?;
        let mut mm = Vec::new();
        self.write_mm_u16(&mut mm);
        let bytes: Vec<u8> = mm.iter().flat_map(|v| v.to_be_bytes()).collect();
        writer.write_image_data(&bytes).map_err(encode_err)?;
        writer.finish().map_err(encode_err)
    }

    /// Writes the frame as 16-bit millimetres: rounded to the nearest mm (half away from
    /// zero), clamped to 1..=65535 for valid pixels, 0 for invalid ones. `out` is resized
    /// to the pixel count (no allocation once it has the capacity).
    pub fn write_mm_u16(&self, out: &mut Vec<u16>) {
        out.clear();
        out.resize(self.depth_m.len(), 0);
        for (m, &d) in out.iter_mut().zip(&self.depth_m) {
            *m = depth_to_mm(d);
        }
    }

    /// Quantises the frame in place to whole millimetres, as [`DepthFrame::write_mm_u16`]
    /// stores it, and writes those millimetres to `mm`: afterwards every depth is exactly
    /// `f32::from(mm[i]) * 1e-3` (0 for invalid pixels), the frame a 16-bit sensor or a
    /// recording delivers. One pass, no allocation once `mm` has the capacity.
    pub fn quantise_mm(&mut self, mm: &mut Vec<u16>) {
        mm.clear();
        mm.resize(self.depth_m.len(), 0);
        quantise_mm_slice(&mut self.depth_m, mm);
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Depths, metres, row-major (index v·width + u).
    pub fn depth_m(&self) -> &[f32] {
        &self.depth_m
    }

    /// Mutable depths, metres, row-major. Writers should keep the 0.0 = invalid convention;
    /// the kernel treats NaN/inf/negative values as invalid anyway.
    pub fn depth_m_mut(&mut self) -> &mut [f32] {
        &mut self.depth_m
    }

    /// Depth at pixel (u, v), metres; `None` outside the image.
    pub fn get(&self, u: u32, v: u32) -> Option<f32> {
        if u < self.width && v < self.height {
            self.depth_m
                .get(v as usize * self.width as usize + u as usize)
                .copied()
        } else {
            None
        }
    }

    /// Copies `other` into `self`. No allocation when both have the same size (the normal
    /// case); otherwise `self` is resized, which allocates.
    pub fn copy_from(&mut self, other: &DepthFrame) {
        self.width = other.width;
        self.height = other.height;
        if self.depth_m.len() == other.depth_m.len() {
            self.depth_m.copy_from_slice(&other.depth_m);
        } else {
            self.depth_m.clone_from(&other.depth_m);
        }
    }
}

/// Largest depth image the loaders and the camera configs accept, pixels (4096 × 4096:
/// 64 MiB as `f32`; a Kinect frame has 307 200). Checked before anything of that size is
/// allocated.
pub const MAX_FRAME_PIXELS: u64 = 1 << 24;

/// The header's size against the expected one, else against [`MAX_FRAME_PIXELS`].
fn check_png_size(
    path: &Path,
    width: u32,
    height: u32,
    expected: Option<(u32, u32)>,
) -> Result<(), DepthError> {
    match expected {
        Some((w, h)) if (w, h) != (width, height) => Err(DepthError::FrameSize {
            frame_width: width,
            frame_height: height,
            camera_width: w,
            camera_height: h,
        }),
        _ if u64::from(width) * u64::from(height) > MAX_FRAME_PIXELS => {
            Err(DepthError::PngTooLarge {
                path: path.to_path_buf(),
                width,
                height,
                max_pixels: MAX_FRAME_PIXELS,
            })
        }
        _ => Ok(()),
    }
}

/// [`DepthFrame::quantise_mm`] on a slice of pixels (e.g. one row, while it is still in
/// cache): each `depth_m[i]` (metres) is rounded to whole millimetres, written to `mm[i]` and
/// back as `f32::from(mm[i]) * 1e-3`. Pixels past the shorter of the two are left alone.
pub fn quantise_mm_slice(depth_m: &mut [f32], mm: &mut [u16]) {
    for (m, d) in mm.iter_mut().zip(depth_m.iter_mut()) {
        *m = depth_to_mm(*d);
        *d = f32::from(*m) * 1e-3;
    }
}

/// One depth (metres) as 16-bit millimetres: round half away from zero, clamped to
/// 1..=65535; 0 for invalid depths (≤ 0, NaN, ±inf). Equal to
/// `(d * 1000.0).round().clamp(1.0, 65535.0) as u16` for valid `d`, but written with selects
/// and a truncating cast so loops over it vectorise (`f32::round` is a libm call on the
/// baseline x86-64 target).
#[inline(always)]
fn depth_to_mm(d: f32) -> u16 {
    let valid = d > 0.0 && d < f32::INFINITY;
    let x = if valid { d * 1000.0 } else { 0.0 };
    // Clamping before rounding gives the same result as after for these bounds.
    let x = if x > 1.0 { x } else { 1.0 };
    let x = if x < 65535.0 { x } else { 65535.0 };
    // Round to the nearest integer with the 1.5·2²³ trick (ties to even, exact for
    // x < 2²²; the integer lands in the low mantissa bits, so no saturating float-to-int
    // cast, which the baseline target cannot vectorise), then send ties that went down
    // up instead (x − n is exact here): half away from zero, as `f32::round`.
    const MAGIC: f32 = 12_582_912.0;
    let y = x + MAGIC;
    let n = y - MAGIC;
    let tie_down = x - n == 0.5;
    let k = y
        .to_bits()
        .wrapping_sub(MAGIC.to_bits())
        .wrapping_add(u32::from(tie_down));
    if valid {
        k as u16
    } else {
        0
    }
}
