//! Discovery scope as ROS 2 Jazzy defines it: `ROS_DOMAIN_ID` and
//! `ROS_AUTOMATIC_DISCOVERY_RANGE` (`LOCALHOST`, `SUBNET`, `OFF`), over the config's values.

use std::net::{IpAddr, Ipv4Addr};

use rustdds::{DomainParticipant, DomainParticipantBuilder};
use serde::{Deserialize, Serialize};

use crate::Ros2Error;

/// How far participants are looked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DiscoveryRange {
    /// This machine only: RustDDS sends and announces on 127.0.0.1 only.
    #[default]
    Localhost,
    /// Every interface, multicast discovery (the DDS default).
    Subnet,
    /// No discovery beyond this participant's own interfaces (RustDDS has no switch for a
    /// fully closed participant: no interface is used for announcements).
    Off,
}

impl DiscoveryRange {
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`'s values (upper case, as ROS 2 spells them).
    pub fn from_env_value(value: &str) -> Result<Self, Ros2Error> {
        match value.trim().to_ascii_uppercase().as_str() {
            "LOCALHOST" => Ok(Self::Localhost),
            "SUBNET" | "SYSTEM_DEFAULT" => Ok(Self::Subnet),
            "OFF" => Ok(Self::Off),
            _ => Err(Ros2Error::Setting {
                key: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                expected: "LOCALHOST, SUBNET or OFF",
                value: value.to_string(),
            }),
        }
    }
}

/// Domain id and range after the environment: a set `ROS_DOMAIN_ID` /
/// `ROS_AUTOMATIC_DISCOVERY_RANGE` overrides the config, as in ROS 2.
pub fn effective(
    domain_id: u16,
    range: DiscoveryRange,
    env: impl Fn(&str) -> Option<String>,
) -> Result<(u16, DiscoveryRange), Ros2Error> {
    let domain = match env("ROS_DOMAIN_ID").filter(|v| !v.trim().is_empty()) {
        Some(v) => {
            v.trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or(Ros2Error::Setting {
                    key: "ROS_DOMAIN_ID",
                    expected: "an integer 0 to 232",
                    value: v.clone(),
                })?
        }
        None => domain_id,
    };
    let range = match env("ROS_AUTOMATIC_DISCOVERY_RANGE").filter(|v| !v.trim().is_empty()) {
        Some(v) => DiscoveryRange::from_env_value(&v)?,
        None => range,
    };
    Ok((domain, range))
}

/// A RustDDS participant on `domain_id` limited to `range`.
pub fn participant(domain_id: u16, range: DiscoveryRange) -> Result<DomainParticipant, Ros2Error> {
    let builder = DomainParticipantBuilder::new(domain_id);
    let builder = match range {
        DiscoveryRange::Localhost => builder
            .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
            .same_host_loopback(true),
        DiscoveryRange::Subnet => builder,
        DiscoveryRange::Off => builder
            .with_only_networks(Vec::<IpAddr>::new())
            .same_host_loopback(false),
    };
    builder
        .build()
        .map_err(|e| Ros2Error::create("participant", e))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_environment_overrides_the_config_as_in_ros2() {
        let none = |_: &str| None;
        assert_eq!(
            effective(3, DiscoveryRange::Localhost, none).unwrap(),
            (3, DiscoveryRange::Localhost)
        );
        let env = |k: &str| match k {
            "ROS_DOMAIN_ID" => Some("42".to_string()),
            "ROS_AUTOMATIC_DISCOVERY_RANGE" => Some("subnet".to_string()),
            _ => None,
        };
        assert_eq!(
            effective(3, DiscoveryRange::Localhost, env).unwrap(),
            (42, DiscoveryRange::Subnet)
        );
        let bad = |k: &str| (k == "ROS_DOMAIN_ID").then(|| "300".to_string());
        assert!(effective(0, DiscoveryRange::Off, bad).is_err());
        let bad = |k: &str| (k == "ROS_AUTOMATIC_DISCOVERY_RANGE").then(|| "LAN".to_string());
        assert!(effective(0, DiscoveryRange::Off, bad).is_err());
    }
}
