//! `sensor_msgs/msg/Image` depth payloads → a [`CapturedFrame`], decoded in one pass from
//! the received bytes into the frame's metres and millimetres. `32FC1` metres are rounded to
//! whole millimetres (what a recording holds, so `replay --check` sees the same frame).

use ca_control::CapturedFrame;
use ca_record::wire::CdrReader;

use crate::inputs::InputFault;

/// Header fields of a depth image.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageHeader {
    /// Header stamp (capture time), ns since the ROS epoch.
    pub stamp_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Bytes per row.
    pub step: usize,
    /// `true`: 32FC1 metres; `false`: 16UC1 millimetres.
    pub float_m: bool,
}

/// Why an image was refused, with what was seen.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageRefusal {
    /// The cause.
    pub fault: InputFault,
    /// What was seen, for the log.
    pub detail: String,
}

fn refuse(fault: InputFault, detail: impl Into<String>) -> ImageRefusal {
    ImageRefusal {
        fault,
        detail: detail.into(),
    }
}

/// Reads and checks an image payload; on success fills `out` (its size must be the image's:
/// `expected_size` = the camera_info's width and height) and returns the header.
pub fn decode_depth(
    payload: &[u8],
    expected_size: Option<(u32, u32)>,
    out: &mut CapturedFrame,
) -> Result<ImageHeader, ImageRefusal> {
    let malformed = |e: ca_record::wire::CdrFault| {
        refuse(
            InputFault::MalformedImage,
            format!("{} at byte {}", e.what, e.offset),
        )
    };
    let mut r = CdrReader::new(payload).map_err(malformed)?;
    let (stamp_ns, _frame) = r.header().map_err(malformed)?;
    let height = r.u32().map_err(malformed)?;
    let width = r.u32().map_err(malformed)?;
    let encoding = r.string().map_err(malformed)?;
    let big_endian = r.u8().map_err(malformed)? != 0;
    let step = r.u32().map_err(malformed)? as usize;
    let data = r.bytes_seq().map_err(malformed)?;
    let float_m = match encoding.as_str() {
        "16UC1" | "mono16" => false,
        "32FC1" => true,
        other => {
            return Err(refuse(
                InputFault::WrongEncoding,
                format!("encoding {other:?}, want 16UC1 (mm) or 32FC1 (m)"),
            ))
        }
    };
    if big_endian {
        return Err(refuse(InputFault::BigEndian, "is_bigendian = 1"));
    }
    if expected_size != Some((width, height)) {
        return Err(refuse(
            InputFault::CameraInfoMismatch,
            format!("image {width}×{height}, camera_info {expected_size:?}"),
        ));
    }
    let (w, h) = (width as usize, height as usize);
    let bpp = if float_m { 4 } else { 2 };
    if step < w * bpp || data.len() < step.saturating_mul(h) || step == 0 {
        return Err(refuse(
            InputFault::MalformedImage,
            format!("step {step}, {} data bytes for {w}×{h}", data.len()),
        ));
    }
    if out.depth.width() != width || out.depth.height() != height {
        return Err(refuse(
            InputFault::CameraInfoMismatch,
            format!(
                "image {width}×{height}, camera model {}×{}",
                out.depth.width(),
                out.depth.height()
            ),
        ));
    }
    out.mm.clear();
    let depth = out.depth.depth_m_mut();
    for (row, out_row) in data
        .chunks_exact(step)
        .take(h)
        .zip(depth.chunks_exact_mut(w))
    {
        let row = &row[..w * bpp];
        if float_m {
            for (px, d) in row.chunks_exact(4).zip(out_row.iter_mut()) {
                let m = f32::from_le_bytes([px[0], px[1], px[2], px[3]]);
                let mm = if m.is_finite() && m > 0.0 {
                    (m * 1e3).round().min(f32::from(u16::MAX)) as u16
                } else {
                    0
                };
                // Quantised to the millimetres the recording stores, so that a replay of
                // the recording sees the very frame perception saw.
                *d = f32::from(mm) * 1e-3;
                out.mm.push(mm);
            }
        } else {
            for (px, d) in row.chunks_exact(2).zip(out_row.iter_mut()) {
                let mm = u16::from_le_bytes([px[0], px[1]]);
                // The expression of DepthFrame::from_mm_u16 (replay agrees bit for bit).
                *d = f32::from(mm) * 1e-3;
                out.mm.push(mm);
            }
        }
    }
    Ok(ImageHeader {
        stamp_ns,
        width,
        height,
        step,
        float_m,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use ca_record::wire::CdrWriter;

    /// A 16UC1 or 32FC1 image of 3 × 2 pixels, rows padded by `pad` bytes.
    fn image(float_m: bool, pad: usize, big_endian: u8) -> Vec<u8> {
        let mm = [1000u16, 0, 1500, 2000, 2500, 3000];
        let bpp = if float_m { 4 } else { 2 };
        let step = 3 * bpp + pad;
        let mut data = vec![0u8; step * 2];
        for (i, &v) in mm.iter().enumerate() {
            let at = (i / 3) * step + (i % 3) * bpp;
            if float_m {
                let m = if v == 0 {
                    f32::NAN
                } else {
                    f32::from(v) * 1e-3
                };
                data[at..at + 4].copy_from_slice(&m.to_le_bytes());
            } else {
                data[at..at + 2].copy_from_slice(&v.to_le_bytes());
            }
        }
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        w.header(5_000_000_000, "camera");
        w.u32(2);
        w.u32(3);
        w.string(if float_m { "32FC1" } else { "16UC1" });
        w.u8(big_endian);
        w.u32(step as u32);
        w.seq_len(data.len());
        for b in data {
            w.u8(b);
        }
        buf
    }

    fn frame() -> CapturedFrame {
        CapturedFrame {
            stamp_ns: 0,
            depth: ca_depth::DepthFrame::new(3, 2),
            mm: Vec::with_capacity(6),
        }
    }

    #[test]
    fn padded_16uc1_and_32fc1_rows_decode_to_the_same_millimetres() {
        for float_m in [false, true] {
            let mut out = frame();
            let h = decode_depth(&image(float_m, 6, 0), Some((3, 2)), &mut out).unwrap();
            assert_eq!(
                (h.stamp_ns, h.width, h.height, h.float_m),
                (5_000_000_000, 3, 2, float_m)
            );
            assert_eq!(out.mm, vec![1000, 0, 1500, 2000, 2500, 3000]);
            assert_eq!(out.depth.depth_m()[2], f32::from(1500u16) * 1e-3);
            assert_eq!(out.depth.depth_m()[1], 0.0);
        }
    }

    #[test]
    fn each_bad_image_is_refused_for_its_cause() {
        let mut out = frame();
        let cause = |payload: &[u8], size, out: &mut CapturedFrame| {
            decode_depth(payload, size, out).unwrap_err().fault
        };
        assert_eq!(
            cause(&image(false, 0, 1), Some((3, 2)), &mut out),
            InputFault::BigEndian
        );
        assert_eq!(
            cause(&image(false, 0, 0), Some((4, 2)), &mut out),
            InputFault::CameraInfoMismatch
        );
        assert_eq!(
            cause(&image(false, 0, 0), None, &mut out),
            InputFault::CameraInfoMismatch
        );
        let mut wrong = image(false, 0, 0);
        let at = wrong.windows(5).position(|w| w == b"16UC1").unwrap();
        wrong[at..at + 5].copy_from_slice(b"bgr8\0");
        assert_eq!(
            cause(&wrong, Some((3, 2)), &mut out),
            InputFault::WrongEncoding
        );
    }

    #[test]
    fn truncated_or_corrupted_payloads_never_panic() {
        let good = image(true, 4, 0);
        let mut out = frame();
        for len in 0..good.len() {
            assert!(decode_depth(&good[..len], Some((3, 2)), &mut out).is_err());
        }
        // Every byte set to each of a few values in turn: refused or decoded, never a panic.
        for i in 0..good.len() {
            for v in [0u8, 1, 0x7f, 0xff] {
                let mut bad = good.clone();
                bad[i] = v;
                let _ = decode_depth(&bad, Some((3, 2)), &mut out);
            }
        }
    }
}
