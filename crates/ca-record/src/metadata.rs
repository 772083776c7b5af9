//! Reading the session metadata (MCAP Metadata records) of a recording.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::{op, Record as McapRecord};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::RecordError;

/// Largest non-chunk record accepted (guards allocations against corrupt lengths).
const RECORD_LIMIT_BYTES: usize = 256 << 20;
/// Largest read handed to the reader at once, bytes.
const READ_BYTES: usize = 1 << 20;

/// Session metadata: (name, key → value) per MCAP Metadata record, in file order.
pub type SessionMetadata = Vec<(String, BTreeMap<String, String>)>;

/// The MCAP Metadata records of `path` (an `.mcap` file), in file order: what
/// [`crate::RecorderConfig::metadata`] wrote, or any other writer's metadata (e.g. rosbag2's).
///
/// A linear scan of the data section that skips over chunks without decompressing them, so
/// it also works on a truncated file (no summary needed): a truncated or corrupt file gives
/// the metadata read before the damage (a `tracing` warning says so). Errors only when the
/// file cannot be read at all, is empty or is not MCAP. Never panics on file data.
pub fn read_metadata(path: &Path) -> Result<SessionMetadata, RecordError> {
    let io_err = |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::open(path).map_err(io_err)?;
    let mut magic = [0u8; 8];
    let n = read_full(&mut file, &mut magic).map_err(io_err)?;
    if n == 0 {
        return Err(RecordError::Empty {
            path: path.to_path_buf(),
        });
    }
    if n < magic.len() || magic != *mcap::MAGIC {
        return Err(RecordError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_emit_chunks(true)
        .with_record_length_limit(RECORD_LIMIT_BYTES);
    let mut reader = LinearReader::new_with_options(options);
    let mut out = Vec::new();
    let mut consumed = magic.len() as u64;
    while let Some(event) = reader.next_event() {
        let problem = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.clamp(1, READ_BYTES));
                match file.read(buf) {
                    Ok(k) => {
                        consumed += k as u64;
                        reader.notify_read(k);
                        continue;
                    }
                    // Retry; notify_read(0) would mean end of file.
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => e.to_string(),
                }
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if opcode == op::FOOTER || opcode == op::DATA_END {
                    break;
                }
                if opcode != op::METADATA {
                    continue;
                }
                match mcap::parse_record(opcode, data) {
                    Ok(McapRecord::Metadata(m)) => {
                        out.push((m.name, m.metadata));
                        continue;
                    }
                    Ok(_) => continue,
                    Err(e) => e.to_string(),
                }
            }
            Err(e) => e.to_string(),
        };
        tracing::warn!(
            "{}: metadata read up to byte offset {consumed} only ({problem})",
            path.display()
        );
        break;
    }
    Ok(out)
}

fn read_full(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}
