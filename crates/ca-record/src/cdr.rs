//! A small CDR (OMG XCDR1, as used by ROS 2) encoder and decoder.
//!
//! Layout (OMG CDR 1.x; ROS 2 `rmw` "CDR_LE"): a 4-byte encapsulation header
//! `00 01 00 00` (little-endian), then the fields in declaration order. Every primitive is
//! aligned to its own size (1, 2, 4 or 8 bytes), measured from the first byte after the
//! header. A string is a `u32` length that counts the terminating NUL, the bytes, then the
//! NUL. A sequence is a `u32` element count followed by the elements; a fixed array has no
//! count. No padding is appended after the last field (this matches the `rosbags`
//! serializer byte for byte; the interop test checks it).

/// Bytes of the encapsulation header.
const HEADER_LEN: usize = 4;

/// Appends CDR little-endian data to a caller-owned buffer (reused between messages).
#[derive(Debug)]
pub struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> CdrWriter<'a> {
    /// Clears `buf` and writes the CDR_LE encapsulation header.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let rem = (self.buf.len() - HEADER_LEN) % n;
        if rem != 0 {
            self.buf.resize(self.buf.len() + n - rem, 0);
        }
    }

    /// The CDR `u8` value, aligned to its size after the header.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// The CDR `bool` value, aligned to its size after the header.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// The CDR `u32` value, aligned to its size after the header.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// The CDR `i32` value, aligned to its size after the header.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// The CDR `f32` value, aligned to its size after the header.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// The CDR `f64` value, aligned to its size after the header.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A length prefix for a sequence; saturates at `u32::MAX` (never reached by our data).
    pub fn seq_len(&mut self, len: usize) {
        self.u32(u32::try_from(len).unwrap_or(u32::MAX));
    }

    /// The CDR `string` value, aligned to its size after the header.
    pub fn string(&mut self, s: &str) {
        self.seq_len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// `uint8[]` holding little-endian `u16` samples (an image's pixel data).
    pub fn u16_le_as_bytes_seq(&mut self, data: &[u16]) {
        self.seq_len(data.len() * 2);
        if cfg!(target_endian = "little") {
            // The in-memory bytes are the little-endian bytes: one copy.
            self.buf.extend_from_slice(bytemuck::cast_slice(data));
        } else {
            for v in data {
                self.buf.extend_from_slice(&v.to_le_bytes());
            }
        }
    }

    /// `uint8[]` of a mask: nonzero → 255, zero → 0 (one sized write, vectorised).
    pub fn binary_mask_seq(&mut self, data: &[u8]) {
        self.seq_len(data.len());
        let start = self.buf.len();
        self.buf.resize(start + data.len(), 0);
        for (out, &b) in self.buf[start..].iter_mut().zip(data) {
            *out = if b != 0 { 255 } else { 0 };
        }
    }

    /// `float64[N]` (fixed array, no count).
    pub fn f64_array(&mut self, values: &[f64]) {
        for &v in values {
            self.f64(v);
        }
    }

    /// `float64[]` (sequence).
    pub fn f64_seq(&mut self, values: &[f64]) {
        self.seq_len(values.len());
        self.f64_array(values);
    }

    /// `builtin_interfaces/Time` from integer nanoseconds.
    pub fn time(&mut self, stamp_ns: u64) {
        let (sec, nanosec) = split_ns(stamp_ns);
        self.i32(sec);
        self.u32(nanosec);
    }

    /// `std_msgs/Header`.
    pub fn header(&mut self, stamp_ns: u64, frame_id: &str) {
        self.time(stamp_ns);
        self.string(frame_id);
    }
}

/// Splits nanoseconds into ROS (sec: i32, nanosec: u32); seconds saturate at `i32::MAX`.
pub fn split_ns(stamp_ns: u64) -> (i32, u32) {
    let sec = i32::try_from(stamp_ns / 1_000_000_000).unwrap_or(i32::MAX);
    // The remainder is < 1e9 and fits.
    let nanosec = (stamp_ns % 1_000_000_000) as u32;
    (sec, nanosec)
}

/// Joins ROS (sec, nanosec) into nanoseconds; negative times clamp to 0.
pub fn join_ns(sec: i32, nanosec: u32) -> u64 {
    let sec = u64::try_from(sec).unwrap_or(0);
    sec * 1_000_000_000 + u64::from(nanosec)
}

/// Why a CDR payload could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdrFault {
    /// Byte offset into the message payload (including the header).
    pub offset: usize,
    /// What was expected there.
    pub what: &'static str,
}

/// Reads CDR data (either endianness) with bounds checks; never panics.
#[derive(Debug)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

type Cdr<T> = Result<T, CdrFault>;

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header (CDR_BE 0x0000 or CDR_LE 0x0001).
    pub fn new(data: &'a [u8]) -> Cdr<Self> {
        let little = match data.get(0..2) {
            Some([0x00, 0x01]) => true,
            Some([0x00, 0x00]) => false,
            _ => {
                return Err(CdrFault {
                    offset: 0,
                    what: "CDR encapsulation header (plain CDR, LE or BE)",
                })
            }
        };
        if data.len() < HEADER_LEN {
            return Err(CdrFault {
                offset: 0,
                what: "4-byte CDR header",
            });
        }
        Ok(Self {
            data,
            pos: HEADER_LEN,
            little,
        })
    }

    fn take(&mut self, n: usize, align: usize, what: &'static str) -> Cdr<&'a [u8]> {
        let rem = (self.pos - HEADER_LEN) % align;
        let start = if rem == 0 {
            self.pos
        } else {
            self.pos + align - rem
        };
        let end = start.checked_add(n).ok_or(CdrFault {
            offset: start,
            what,
        })?;
        let slice = self.data.get(start..end).ok_or(CdrFault {
            offset: start,
            what,
        })?;
        self.pos = end;
        Ok(slice)
    }

    fn fixed<const N: usize>(&mut self, what: &'static str) -> Cdr<[u8; N]> {
        let s = self.take(N, N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(s);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    /// The CDR `u8` value, aligned to its size after the header.
    pub fn u8(&mut self) -> Cdr<u8> {
        Ok(self.take(1, 1, "uint8")?[0])
    }

    /// The CDR `u32` value, aligned to its size after the header.
    pub fn u32(&mut self) -> Cdr<u32> {
        Ok(u32::from_le_bytes(self.fixed("uint32")?))
    }

    /// The CDR `i32` value, aligned to its size after the header.
    pub fn i32(&mut self) -> Cdr<i32> {
        Ok(i32::from_le_bytes(self.fixed("int32")?))
    }

    /// The CDR `f64` value, aligned to its size after the header.
    pub fn f64(&mut self) -> Cdr<f64> {
        Ok(f64::from_le_bytes(self.fixed("float64")?))
    }

    /// A sequence count, checked against the bytes left (each element ≥ `min_elem_size`).
    pub fn seq_len(&mut self, min_elem_size: usize) -> Cdr<usize> {
        let at = self.pos;
        let n = self.u32()? as usize;
        let left = self.data.len().saturating_sub(self.pos);
        if n.saturating_mul(min_elem_size.max(1)) > left {
            return Err(CdrFault {
                offset: at,
                what: "sequence length within the message",
            });
        }
        Ok(n)
    }

    /// The CDR `string` value, aligned to its size after the header.
    pub fn string(&mut self) -> Cdr<String> {
        let at = self.pos;
        let n = self.seq_len(1)?;
        let bytes = self.take(n, 1, "string bytes")?;
        let body = match bytes.split_last() {
            Some((0, body)) => body,
            // Tolerate a missing NUL (some writers emit length 0 for "").
            _ => bytes,
        };
        String::from_utf8(body.to_vec()).map_err(|_| CdrFault {
            offset: at,
            what: "UTF-8 string",
        })
    }

    /// `uint8[]` borrowed from the payload.
    pub fn bytes_seq(&mut self) -> Cdr<&'a [u8]> {
        let n = self.seq_len(1)?;
        self.take(n, 1, "uint8[] data")
    }

    /// The CDR `f64_seq` value, aligned to its size after the header.
    pub fn f64_seq(&mut self) -> Cdr<Vec<f64>> {
        let n = self.seq_len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }

    /// The CDR `f64_array` value, aligned to its size after the header.
    pub fn f64_array<const N: usize>(&mut self) -> Cdr<[f64; N]> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// `builtin_interfaces/Time` as nanoseconds.
    pub fn time(&mut self) -> Cdr<u64> {
        let sec = self.i32()?;
        let nanosec = self.u32()?;
        Ok(join_ns(sec, nanosec))
    }

    /// `std_msgs/Header` as (stamp_ns, frame_id).
    pub fn header(&mut self) -> Cdr<(u64, String)> {
        let stamp = self.time()?;
        Ok((stamp, self.string()?))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn string_layout_matches_the_cdr_rule() {
        // A u8 then a string: the length is aligned to 4 after the header, counts the NUL.
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        w.u8(7);
        w.string("ab");
        assert_eq!(buf, [0, 1, 0, 0, 7, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]);
    }

    #[test]
    fn f64_is_aligned_to_eight_after_the_header() {
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        w.u32(1);
        w.f64(1.0);
        assert_eq!(buf.len(), 4 + 8 + 8);
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.u32().unwrap(), 1);
        assert_eq!(r.f64().unwrap(), 1.0);
    }

    #[test]
    fn reader_rejects_short_and_lying_payloads() {
        assert!(CdrReader::new(&[]).is_err());
        assert!(CdrReader::new(&[0, 1]).is_err());
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f]).unwrap();
        assert!(r.string().is_err());
    }

    #[test]
    fn time_round_trips_through_sec_nanosec() {
        for ns in [0u64, 1, 999_999_999, 1_000_000_000, 1_234_567_890_123] {
            let (s, n) = split_ns(ns);
            assert_eq!(join_ns(s, n), ns);
        }
    }
}
