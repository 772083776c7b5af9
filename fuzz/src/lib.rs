//! The bodies of the fuzz targets: each takes arbitrary bytes and must return without a
//! panic, an abort or an unbounded allocation, whatever the bytes are.

use std::io::Write;
use std::path::PathBuf;

/// The daemon's config loader (`ca-daemon` is a binary crate: its module is compiled here).
#[allow(dead_code, unreachable_pub, missing_docs)]
#[path = "../../crates/ca-daemon/src/config.rs"]
mod config;

/// The live view's config section, which the daemon's config holds (`crate::live`).
#[allow(dead_code, unreachable_pub, missing_docs)]
#[path = "../../crates/ca-daemon/src/live/config.rs"]
mod live_config;

mod live {
    pub use super::live_config::LiveConfig;
}

/// A per-process scratch file under the system temp dir holding `data` (the loaders under
/// test read paths).
fn scratch(name: &str, data: &[u8]) -> PathBuf {
    let path = std::env::temp_dir().join(format!("ca-fuzz-{}-{name}", std::process::id()));
    let mut f = std::fs::File::create(&path).expect("scratch file");
    f.write_all(data).expect("scratch write");
    path
}

/// `DepthFrame::load_png_mm` and `load_png_mm_sized` (640 × 480) on `data` as a file.
pub fn depth_png(data: &[u8]) {
    let path = scratch("frame.png", data);
    if let Ok(f) = ca_depth::DepthFrame::load_png_mm(&path) {
        assert!(u64::from(f.width()) * u64::from(f.height()) <= ca_depth::MAX_FRAME_PIXELS);
    }
    let _ = ca_depth::DepthFrame::load_png_mm_sized(&path, 640, 480);
}

/// `DepthFrame::from_raw_bytes` (16UC1 / 32FC1) with the size, step and layout taken from
/// the first 11 bytes.
pub fn depth_raw(data: &[u8]) {
    let Some((head, pixels)) = data.split_at_checked(11) else {
        return;
    };
    let u16_at = |i: usize| u32::from(u16::from_le_bytes([head[i], head[i + 1]]));
    let (width, height) = (u16_at(0), u16_at(2));
    let step = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
    let bpp = usize::from(head[8] % 5);
    let big_endian = head[9] & 1 == 1;
    // Larger steps than the data could hold are errors; keep them plausible half the time.
    let step = if head[10] & 1 == 0 { step % 4096 } else { step };
    if let Ok(f) =
        ca_depth::DepthFrame::from_raw_bytes(width, height, step, bpp, big_endian, pixels)
    {
        assert_eq!(f.depth_m().len(), width as usize * height as usize);
        assert!(f.depth_m().iter().all(|d| d.is_finite() && *d >= 0.0));
    }
}

/// Every CDR decoder of ca-record on `data` as a message payload.
pub fn cdr_decoders(data: &[u8]) {
    ca_record::fuzzing::decode_all(data);
}

/// `SessionReader` (open, drain) and `read_metadata` on `data` as an MCAP file.
pub fn mcap_reader(data: &[u8]) {
    let path = scratch("bag.mcap", data);
    if let Ok(reader) = ca_record::SessionReader::open(&path, &ca_record::TopicSelection::default())
    {
        for item in reader {
            let _ = item;
        }
    }
    let _ = ca_record::read_metadata(&path);
}

/// The config loader on `data`: lines starting with `--set ` are overrides, the rest is the
/// file. A loaded config must then pass the daemon's `validate` (it did, inside `load`).
pub fn config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut file = String::new();
    let mut overrides = Vec::new();
    for line in text.lines() {
        match line.strip_prefix("--set ") {
            Some(item) => overrides.push(item.to_string()),
            None => {
                file.push_str(line);
                file.push('\n');
            }
        }
    }
    let path = scratch("config.toml", file.as_bytes());
    let _ = config::load(&path, &overrides);
}
