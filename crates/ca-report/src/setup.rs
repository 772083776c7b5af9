//! What the report needs from the session's config (stored in the recording's `ca_config`
//! metadata): ρ, the camera pose, the URDF and the control points.

use std::path::{Path, PathBuf};

use ca_depth::CameraIntrinsics;
use ca_kin::{Chain, ControlPointSpec, ControlPoints};
use nalgebra::Isometry3;

/// What the report needs of a session's config; the host program (the daemon) parses its
/// own config format into it ([`ConfigReader`]).
#[derive(Debug, Clone)]
pub struct SessionConfig {
    /// Intrinsics of the depth camera (camera info in the recording wins when present).
    pub intrinsics: CameraIntrinsics,
    /// The camera's pose, or why the config does not give one.
    pub world_from_camera: Result<Isometry3<f64>, String>,
    /// URDF of the arm.
    pub urdf: PathBuf,
    /// Control points; empty = ca-kin's default set.
    pub control_points: Vec<ControlPointSpec>,
    /// Height of the support-plane filter, world frame, m; `None` = filter off.
    pub support_plane_z_m: Option<f64>,
}

/// How to read the recorded config: the host's parser and its defaults.
pub struct ConfigReader<'a> {
    /// Parses the recorded config text (`Err` = not understood; its message goes into a note).
    pub parse: &'a dyn Fn(&str) -> anyhow::Result<SessionConfig>,
    /// The config of a session that recorded none.
    pub defaults: SessionConfig,
}

impl std::fmt::Debug for ConfigReader<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConfigReader")
            .field("defaults", &self.defaults)
            .finish_non_exhaustive()
    }
}

/// Metadata record name and key of the daemon's effective config TOML.
const CONFIG_NAME: &str = "ca_config";
const CONFIG_KEY: &str = "toml";
/// ρ when the recording does not say, m (SPEC §3 default).
const DEFAULT_RHO_M: f64 = 0.4;

/// The arm model of the session.
pub struct Kinematics {
    /// The chain (limits, FK).
    pub chain: Chain,
    /// The control spheres.
    pub points: ControlPoints,
}

/// The session set-up as far as the report can know it.
pub struct Setup {
    /// The config (from the recording, else defaults).
    pub config: SessionConfig,
    /// Surveillance distance ρ, m.
    pub rho_m: f64,
    /// The arm model, or why it is unavailable.
    pub kinematics: Result<Kinematics, String>,
    /// Notes for summary.md (defaults used, model missing, …).
    pub notes: Vec<String>,
}

impl Setup {
    /// Joint names to read joint states with (the model's, else `lwr_joint_1..7`).
    pub fn joint_names(&self) -> [String; 7] {
        match &self.kinematics {
            Ok(k) => k.chain.joint_names().clone(),
            Err(_) => std::array::from_fn(|i| format!("lwr_joint_{}", i + 1)),
        }
    }
}

/// Reads the config metadata of `path` (never fails: falls back to defaults with a note).
pub fn load(path: &Path, reader: &ConfigReader<'_>) -> Setup {
    let mut notes = Vec::new();
    let toml_text = match ca_record::read_metadata(path) {
        Ok(records) => records
            .into_iter()
            .find(|(name, _)| name == CONFIG_NAME)
            .and_then(|(_, mut map)| map.remove(CONFIG_KEY)),
        Err(e) => {
            notes.push(format!("metadata unreadable ({e})"));
            None
        }
    };
    let (config, rho_m) = match &toml_text {
        Some(text) => {
            let rho_m = rho_from_toml(text).unwrap_or(DEFAULT_RHO_M);
            let config = (reader.parse)(text).unwrap_or_else(|e| {
                notes.push(format!(
                    "recorded config not understood, defaults used ({e:#})"
                ));
                reader.defaults.clone()
            });
            (config, rho_m)
        }
        None => {
            notes.push(format!(
                "no `{CONFIG_NAME}` metadata in the recording: default config used \
                 (ρ = {DEFAULT_RHO_M} m, default camera pose and URDF)"
            ));
            (reader.defaults.clone(), DEFAULT_RHO_M)
        }
    };
    let kinematics = kinematics(&config);
    if let Err(reason) = &kinematics {
        notes.push(reason.clone());
    }
    Setup {
        config,
        rho_m,
        kinematics,
        notes,
    }
}

/// `perception.rho_m` from config TOML (read directly, so an older/newer config still gives ρ).
fn rho_from_toml(text: &str) -> Option<f64> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let value = table.get("perception")?.get("rho_m")?;
    value
        .as_float()
        .or_else(|| value.as_integer().map(|i| i as f64))
        .filter(|r| r.is_finite() && *r > 0.0)
}

fn kinematics(config: &SessionConfig) -> Result<Kinematics, String> {
    let urdf: PathBuf = config.urdf.clone();
    let chain = Chain::from_urdf_path(&urdf).map_err(|e| {
        format!(
            "arm model {} unavailable ({e}): joint limits and control spheres not drawn",
            urdf.display()
        )
    })?;
    let specs = if config.control_points.is_empty() {
        ca_kin::default_control_points()
    } else {
        config.control_points.clone()
    };
    let points = ControlPoints::new(&chain, &specs)
        .map_err(|e| format!("control points unusable ({e}): control spheres not drawn"))?;
    Ok(Kinematics { chain, points })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn rho_is_read_from_the_perception_table_with_fallbacks() {
        assert_eq!(rho_from_toml("[perception]\nrho_m = 0.25\n"), Some(0.25));
        assert_eq!(rho_from_toml("[perception]\nrho_m = 1\n"), Some(1.0));
        assert_eq!(rho_from_toml("[perception]\nalpha = 6.0\n"), None);
        assert_eq!(rho_from_toml("[perception]\nrho_m = -1.0\n"), None);
        assert_eq!(rho_from_toml("not toml ["), None);
    }
}
