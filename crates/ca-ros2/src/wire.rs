//! RustDDS adapters that move CDR payloads as bytes: received samples are copied once, with
//! their encapsulation header, into a recycled buffer (decoded later by the consumer, straight
//! into its own frame or joint vector); sent ones are the bytes of ca-record's encoder, the
//! encoder of the recordings.

use crossbeam_channel::Receiver;
use rustdds::bytes::Bytes;
use rustdds::no_key::{Decode, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier;

/// A received sample: plain CDR with its 4-byte encapsulation header.
#[derive(Debug, Default)]
pub struct Payload(pub Vec<u8>);

/// A sample to send: plain little-endian CDR with its header, as ca-record writes it.
#[derive(Debug)]
pub struct Encoded(pub Vec<u8>);

/// A payload in a representation we do not read (XCDR2, PL_CDR).
#[derive(Debug, thiserror::Error)]
#[error("unsupported CDR representation {0:?}")]
pub struct Unsupported(pub RepresentationIdentifier);

/// Reader adapter for [`Payload`].
#[derive(Debug)]
pub struct PayloadAdapter;

impl DeserializerAdapter<Payload> for PayloadAdapter {
    type Error = Unsupported;
    type Decoded = Payload;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }

    fn transform_decoded(decoded: Payload) -> Payload {
        decoded
    }
}

/// Copies a sample into a buffer from `pool` (a new one when the pool is empty).
#[derive(Debug, Clone)]
pub struct PayloadDecoder {
    /// Buffers given back by the consumer.
    pub pool: Receiver<Vec<u8>>,
}

impl<'de> Decode<'de, Payload> for PayloadDecoder {
    type Error = Unsupported;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<Payload, Unsupported> {
        let kind = if encoding == RepresentationIdentifier::CDR_LE {
            1
        } else if encoding == RepresentationIdentifier::CDR_BE {
            0
        } else {
            return Err(Unsupported(encoding));
        };
        let mut buf = self.pool.try_recv().unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(&[0, kind, 0, 0]);
        buf.extend_from_slice(input_bytes);
        Ok(Payload(buf))
    }
}

/// Writer adapter for [`Encoded`].
#[derive(Debug)]
pub struct EncodedAdapter;

impl SerializerAdapter<Encoded> for EncodedAdapter {
    type Error = Unsupported;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &Encoded) -> Result<Bytes, Unsupported> {
        // RustDDS writes the encapsulation header itself.
        Ok(Bytes::copy_from_slice(value.0.get(4..).unwrap_or(&[])))
    }
}

/// The DDS topic name of ROS topic `name` (`/a/b` → `rt/a/b`).
pub fn dds_topic(name: &str) -> String {
    format!("rt/{}", name.trim_start_matches('/'))
}

/// The DDS type name of ROS type `pkg/msg/Name` (→ `pkg::msg::dds_::Name_`).
pub fn dds_type(ros_type: &str) -> String {
    let mut parts = ros_type.split('/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some(kind), Some(name)) => format!("{pkg}::{kind}::dds_::{name}_"),
        _ => ros_type.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names_map_to_dds_names_as_rmw_does() {
        assert_eq!(dds_topic("/joint_states"), "rt/joint_states");
        assert_eq!(
            dds_type("sensor_msgs/msg/Image"),
            "sensor_msgs::msg::dds_::Image_"
        );
    }
}
