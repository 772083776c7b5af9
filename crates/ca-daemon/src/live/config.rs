//! `[live]`: the Foxglove WebSocket live view of a realtime session.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// `[live]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Serve the live view in realtime sessions (`--live` turns it on too).
    pub enabled: bool,
    /// `HOST:PORT` the WebSocket server binds; port 0 = a free port.
    pub address: String,
    /// Rate cap of `/tf`, `/joint_states`, `/ca/joint_command` and `/ca/control_state`, Hz.
    pub state_rate_hz: f64,
    /// Rate cap of depth image, mask and camera info, Hz; 0 = every frame (camera rate).
    pub image_rate_hz: f64,
    /// Messages the server queues per client before it drops the oldest.
    pub client_backlog: usize,
    /// Records each producer thread (control, perception) can queue for the live thread.
    pub queue_capacity: usize,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            address: "127.0.0.1:8765".into(),
            state_rate_hz: 50.0,
            image_rate_hz: 0.0,
            client_backlog: 32,
            queue_capacity: 256,
        }
    }
}

/// Largest `live.client_backlog` and `live.queue_capacity`.
const MAX_QUEUE: usize = 65_536;

impl LiveConfig {
    /// The range checks of `[live]` (errors name the key).
    pub fn validate(&self) -> Result<()> {
        split_address(&self.address)?;
        for (key, hz) in [
            ("live.state_rate_hz", self.state_rate_hz),
            ("live.image_rate_hz", self.image_rate_hz),
        ] {
            if !(hz.is_finite() && (0.0..=10_000.0).contains(&hz)) {
                bail!("key `{key}` must be a finite number >= 0.0 and <= 10000.0, got {hz:?}");
            }
        }
        if self.state_rate_hz == 0.0 {
            bail!("key `live.state_rate_hz` must be > 0.0, got 0.0");
        }
        for (key, n) in [
            ("live.client_backlog", self.client_backlog),
            ("live.queue_capacity", self.queue_capacity),
        ] {
            if n == 0 || n > MAX_QUEUE {
                bail!("key `{key}` must be 1 to {MAX_QUEUE}, got {n}");
            }
        }
        Ok(())
    }
}

/// `HOST:PORT` → (host, port); the host may be a name or an address (IPv6 in brackets).
pub fn split_address(address: &str) -> Result<(String, u16)> {
    let parsed = address.rsplit_once(':').and_then(|(host, port)| {
        let host = host.trim_start_matches('[').trim_end_matches(']');
        Some((host.to_string(), port.parse::<u16>().ok()?)).filter(|(h, _)| !h.is_empty())
    });
    match parsed {
        Some(hp) => Ok(hp),
        None => bail!("key `live.address` must be HOST:PORT (port 0 to 65535), got {address:?}"),
    }
}

/// Period of a rate cap, ns (0 Hz = no cap).
pub fn period_ns(rate_hz: f64) -> u64 {
    if rate_hz > 0.0 {
        (1e9 / rate_hz).round() as u64
    } else {
        0
    }
}

impl LiveConfig {
    /// Applies the `--live [HOST:PORT]` flag: `Some("")` turns the view on at
    /// `live.address`, `Some(address)` at that address, `None` leaves the config as it is.
    pub fn apply_flag(&mut self, flag: Option<&str>) -> anyhow::Result<()> {
        use anyhow::Context as _;
        if let Some(address) = flag {
            self.enabled = true;
            if !address.is_empty() {
                self.address = address.to_string();
            }
            self.validate().context("--live")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn addresses_split_into_host_and_port() {
        assert_eq!(
            split_address("127.0.0.1:0").unwrap(),
            ("127.0.0.1".into(), 0)
        );
        assert_eq!(split_address("[::1]:8765").unwrap(), ("::1".into(), 8765));
        for bad in ["127.0.0.1", ":80", "host:99999", "host:x", ""] {
            assert!(split_address(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn every_bad_value_names_its_key() {
        type Spoil = fn(&mut LiveConfig);
        let cases: [(&str, Spoil); 6] = [
            ("live.address", |c| c.address = "nowhere".into()),
            ("live.state_rate_hz", |c| c.state_rate_hz = 0.0),
            ("live.state_rate_hz", |c| c.state_rate_hz = f64::NAN),
            ("live.image_rate_hz", |c| c.image_rate_hz = -1.0),
            ("live.client_backlog", |c| c.client_backlog = 0),
            ("live.queue_capacity", |c| c.queue_capacity = 1 << 20),
        ];
        LiveConfig::default().validate().unwrap();
        for (key, spoil) in cases {
            let mut c = LiveConfig::default();
            spoil(&mut c);
            let err = c.validate().unwrap_err().to_string();
            assert!(err.contains(key), "{key}: {err}");
        }
    }
}
