//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `ca-depth`. I/O and codec variants carry the cause as
/// their `source()` (print the chain, e.g. anyhow's `{:#}`), not in their own message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DepthError {
    /// A camera intrinsic is out of range (non-finite, non-positive focal length, empty image).
    #[error("invalid camera intrinsics: {field} = {value}")]
    InvalidIntrinsics {
        /// Name of the offending field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter is out of range.
    #[error("invalid parameter: {name} = {value}")]
    InvalidParameter {
        /// Name of the offending parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A pixel buffer does not hold width × height values.
    #[error("buffer holds {actual} values, expected {width}x{height} = {expected}")]
    BufferSize {
        /// Image width in pixels.
        width: u32,
        /// Image height in pixels.
        height: u32,
        /// width × height.
        expected: usize,
        /// Values actually given.
        actual: usize,
    },
    /// A frame's size differs from the camera's (or another frame's).
    #[error(
        "frame is {frame_width}x{frame_height} but the camera is {camera_width}x{camera_height}"
    )]
    FrameSize {
        /// Frame width in pixels.
        frame_width: u32,
        /// Frame height in pixels.
        frame_height: u32,
        /// Camera (expected) width in pixels.
        camera_width: u32,
        /// Camera (expected) height in pixels.
        camera_height: u32,
    },
    /// A file could not be opened, read or written.
    #[error("cannot access {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A PNG file could not be decoded.
    #[error("{}: cannot decode PNG", path.display())]
    PngDecode {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: png::DecodingError,
    },
    /// A PNG file could not be encoded.
    #[error("{}: cannot encode PNG", path.display())]
    PngEncode {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: png::EncodingError,
    },
    /// A PNG is not a 16-bit single-channel (greyscale) image.
    #[error("{}: expected a 16-bit greyscale PNG (millimetres), found {color_type} at {bit_depth} bit", path.display())]
    PngFormat {
        /// The file.
        path: PathBuf,
        /// Colour type found, e.g. "Rgb".
        color_type: String,
        /// Bit depth found.
        bit_depth: u8,
    },
    /// A PNG header claims more pixels than a depth frame may have.
    #[error("{}: PNG header claims {width}x{height} pixels, more than the {max_pixels} a depth frame may have", path.display())]
    PngTooLarge {
        /// The file.
        path: PathBuf,
        /// Width in the header, pixels.
        width: u32,
        /// Height in the header, pixels.
        height: u32,
        /// The limit, pixels.
        max_pixels: u64,
    },
    /// A control point's centre is at or behind the camera plane (z ≤ 0, camera frame).
    #[error("control point {index} is behind the camera (z = {z_m} m in the camera frame)")]
    PointBehindCamera {
        /// Index of the control point in the query.
        index: usize,
        /// Its z coordinate, metres, camera frame.
        z_m: f32,
    },
    /// A control point has a non-finite centre or a negative / non-finite radius.
    #[error("control point {index} is invalid (non-finite centre or bad radius {radius_m} m)")]
    InvalidPoint {
        /// Index of the control point in the query.
        index: usize,
        /// Its radius, metres.
        radius_m: f32,
    },
    /// More control points than the kernel was built for, or an output slice of the wrong length.
    #[error("{count} control points given, kernel built for at most {max} (output slice holds {out_len})")]
    PointCount {
        /// Points given.
        count: usize,
        /// Maximum set in `DistanceKernel::new`.
        max: usize,
        /// Length of the output slice.
        out_len: usize,
    },
}
