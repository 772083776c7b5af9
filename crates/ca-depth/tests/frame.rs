//! Depth frames: PNG (16-bit mm) and raw buffers.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{DepthError, DepthFrame};

// The oracle of "bounded memory" below: the largest single allocation.
#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn png_round_trip_in_millimetres() {
    let dir = std::env::temp_dir().join(format!("ca-depth-frame-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f.png");
    let mm: Vec<u16> = (0..64 * 48).map(|i| (i * 37 % 5000) as u16).collect();
    let frame = DepthFrame::from_mm_u16(64, 48, &mm).unwrap();
    frame.save_png_mm(&path).unwrap();
    let back = DepthFrame::load_png_mm(&path).unwrap();
    let mut out = Vec::new();
    back.write_mm_u16(&mut out);
    assert_eq!(out, mm);
    assert_eq!(back.get(1, 0), Some(0.037));

    // An 8-bit PNG (written with the png crate directly) is rejected with a clear error.
    let path8 = dir.join("g8.png");
    let file = std::fs::File::create(&path8).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), 4, 4);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()
        .unwrap()
        .write_image_data(&[7u8; 16])
        .unwrap();
    let err = DepthFrame::load_png_mm(&path8).unwrap_err();
    assert!(
        matches!(err, DepthError::PngFormat { bit_depth: 8, .. }),
        "{err}"
    );
    assert!(matches!(
        DepthFrame::load_png_mm(&dir.join("missing.png")),
        Err(DepthError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn invalid_values_become_zero_and_sizes_are_checked() {
    let f = DepthFrame::from_m_f32(4, 1, &[f32::NAN, f32::INFINITY, -1.0, 1.5]).unwrap();
    assert_eq!(f.depth_m(), &[0.0, 0.0, 0.0, 1.5]);
    assert!(DepthFrame::from_mm_u16(4, 2, &[0; 7]).is_err());
    let mut out = Vec::new();
    DepthFrame::from_m_f32(3, 1, &[1.2344, 70.0, 0.0])
        .unwrap()
        .write_mm_u16(&mut out);
    assert_eq!(out, [1234, 65535, 0]);
}

#[test]
fn raw_buffers_16uc1_and_32fc1() {
    let le: Vec<u8> = [1000u16, 2500]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let f = DepthFrame::from_raw_bytes(2, 1, 4, 2, false, &le).unwrap();
    assert_eq!(f.depth_m(), &[1.0, 2.5]);
    // 32FC1 big-endian with a padded row step.
    let mut be: Vec<u8> = [1.25f32, f32::NAN]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    be.extend([0u8; 4]);
    let f = DepthFrame::from_raw_bytes(2, 1, 12, 4, true, &be).unwrap();
    assert_eq!(f.depth_m(), &[1.25, 0.0]);
    assert!(DepthFrame::from_raw_bytes(2, 2, 4, 2, false, &le).is_err());
}

/// The reference rounding (libm `round`, half away from zero), the oracle for the fast path.
fn reference_mm(d: f32) -> u16 {
    if d > 0.0 && d.is_finite() {
        (d * 1000.0).round().clamp(1.0, 65535.0) as u16
    } else {
        0
    }
}

#[test]
fn millimetre_quantisation_matches_libm_round_on_edge_values() {
    let mut depths = vec![
        0.0,
        -0.0,
        -1.0,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MIN_POSITIVE,
        1e-7,
        0.0004999,
        0.0005,
        0.0015,
        65.535,
        65.5349,
        65.5355,
        70.0,
        f32::MAX,
    ];
    // Every half-millimetre tie and its neighbours over the whole range, plus a dense sweep.
    for mm in 0..70_000u32 {
        let tie = (mm as f32 + 0.5) * 1e-3;
        depths.extend([
            tie,
            f32::from_bits(tie.to_bits() - 1),
            f32::from_bits(tie.to_bits() + 1),
        ]);
    }
    depths.extend((0..200_000).map(|i| i as f32 * 3.37e-4));
    let n = depths.len() as u32;
    let mut frame = DepthFrame::new(n, 1);
    frame.depth_m_mut().copy_from_slice(&depths);
    let mut mm = Vec::new();
    frame.write_mm_u16(&mut mm);
    for (i, (&d, &m)) in depths.iter().zip(&mm).enumerate() {
        assert_eq!(m, reference_mm(d), "pixel {i}: depth {d:e} m");
    }
    let mut again = Vec::new();
    frame.quantise_mm(&mut again);
    assert_eq!(again, mm);
    for (&d, &m) in frame.depth_m().iter().zip(&mm) {
        assert_eq!(d.to_bits(), (f32::from(m) * 1e-3).to_bits());
    }
}

/// Issue 20, reproduced 1: a ~80-byte PNG whose IHDR claims 30000 × 2147483647 (and one of
/// 60000 × 60000) pixels is rejected from its header: the loader used to allocate the
/// decoder's output buffer first (128 TB: abort; 7.2 GB: allocated, then a decode error).
#[test]
fn a_png_header_claiming_a_huge_image_is_rejected_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(30_000u32, 2_147_483_647u32), (60_000, 60_000)] {
        let path = dir.path().join(format!("claims_{w}x{h}.png"));
        let bytes = ca_testkit::crafted::png_claiming(w, h);
        assert!(bytes.len() < 100, "{} bytes", bytes.len());
        std::fs::write(&path, &bytes).unwrap();
        ca_testkit::reset_largest_allocation_this_thread();
        let err = DepthFrame::load_png_mm(&path).unwrap_err();
        let largest = ca_testkit::largest_allocation_this_thread();
        assert!(largest < 1 << 20, "{largest} bytes allocated at once");
        assert!(
            matches!(err, DepthError::PngTooLarge { width, height, .. } if (width, height) == (w, h)),
            "{err}"
        );
        assert!(err.to_string().contains(&format!("{w}x{h}")), "{err}");
        // Against a camera: the size mismatch is found from the header as well.
        let err = DepthFrame::load_png_mm_sized(&path, 640, 480).unwrap_err();
        assert!(matches!(err, DepthError::FrameSize { .. }), "{err}");
    }
    // The same crafted layout at a plausible size decodes past the header (and then fails on
    // the missing rows): the check is on the size, not on the crafted file.
    let path = dir.path().join("claims_4x4.png");
    std::fs::write(&path, ca_testkit::crafted::png_claiming(4, 4)).unwrap();
    let err = DepthFrame::load_png_mm(&path).unwrap_err();
    assert!(matches!(err, DepthError::PngDecode { .. }), "{err}");
    // A real frame of the camera's size still loads through the sized loader.
    let ok = dir.path().join("ok.png");
    DepthFrame::from_mm_u16(4, 2, &[1000; 8])
        .unwrap()
        .save_png_mm(&ok)
        .unwrap();
    assert_eq!(DepthFrame::load_png_mm_sized(&ok, 4, 2).unwrap().width(), 4);
}

#[test]
fn raw_bytes_with_a_huge_step_are_an_error_not_an_overflow() {
    let err = DepthFrame::from_raw_bytes(2, 3, usize::MAX / 2, 2, false, &[0; 16]).unwrap_err();
    assert!(matches!(err, DepthError::BufferSize { .. }), "{err}");
}
