//! The live view (issue 16): the session's ROS 2 messages, as the recording holds them,
//! served to Foxglove over its WebSocket protocol (the official `foxglove` SDK).
//!
//! ```text
//!  control ──CycleRecord/FaultEvent (≤ state rate)──▶ ring ─┐
//!  perception ──frame records──────────────────────▶ ring ─┼─▶ ca-live: encode + log() ─▶ clients
//! ```
//! [`LiveSink`] is a [`ca_control::RecordSink`] that any realtime driver can take (beside the
//! MCAP recorder, as a tuple). On the control thread it only reads one atomic (does anyone
//! subscribe?), compares a stamp and pushes a `Copy` record into its wait-free `rtrb` ring:
//! no allocation, no lock, no waiting; a full ring drops and counts. The thread `ca-live`
//! builds the messages with the recorder's builders (`records.rs`), encodes them with the
//! recorder's [`ca_record::Encoder`] (same topics, schemas and bytes) and hands them to the
//! SDK, whose per-client queue (`live.client_backlog` messages) drops the oldest for a
//! client that does not keep up. Nothing is encoded for a channel nobody subscribes to.

mod config;
mod server;
mod sink;

pub use config::LiveConfig;
pub use server::LiveView;
pub use sink::LiveSink;

pub(crate) use server::count_sdk_overflows;
