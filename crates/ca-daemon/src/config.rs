//! Session configuration: TOML via serde, `deny_unknown_fields` everywhere, units in key
//! names, errors that name the key and the line.
//!
//! Every key has a default (see `config/lab.toml`, which spells them all out with comments),
//! so a scenario file only states what differs. `--set KEY=VALUE` overrides any key with a
//! TOML value and is validated exactly like the file.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use ca_control::settings::{ControlConfig, PerceptionConfig, TrajectoryConfig};
use serde::{Deserialize, Serialize};

/// The whole session configuration.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Clock, duration, rates, seed.
    pub session: SessionConfig,
    /// The arm: URDF and start pose.
    pub robot: RobotConfig,
    /// The simulated Kinect (intrinsics, pose, noise).
    pub camera: ca_sim::KinectConfig,
    /// Static scene primitives (table, floor, walls).
    pub scene: ca_sim::SceneConfig,
    /// The simulated human.
    pub human: ca_sim::HumanConfig,
    /// The simulated ball.
    pub ball: ca_sim::BallConfig,
    /// Depth-space perception.
    pub perception: PerceptionConfig,
    /// The control law.
    pub control: ControlConfig,
    /// Jerk-limited trajectory stage limits.
    pub trajectory: TrajectoryConfig,
    /// Fault handling and fault injection.
    pub faults: FaultConfig,
    /// MCAP recording.
    pub record: RecordConfig,
}

/// How session time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// Paced by the wall clock; sensor, perception and control on their own threads.
    #[default]
    Realtime,
    /// Simulated clock, as fast as possible, deterministic.
    Lockstep,
}

/// `[session]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SessionConfig {
    /// Session length in seconds of session time.
    pub duration_s: f64,
    /// `realtime` or `lockstep`.
    pub clock: ClockMode,
    /// Control loop rate in Hz.
    pub control_rate_hz: f64,
    /// Realtime clock: SCHED_FIFO priority of the control thread, 1–99; 0 = normal
    /// scheduling. Needs root or CAP_SYS_NICE; without it a warning is logged and the loop
    /// runs at normal priority.
    pub realtime_priority: u8,
    /// Realtime clock: SCHED_FIFO priority of the sensor thread (below the control thread),
    /// 0–99; 0 = normal scheduling.
    pub sensor_priority: u8,
    /// Realtime clock: SCHED_FIFO priority of perception's worker pool (below the sensor),
    /// 0–99; 0 = normal scheduling.
    pub perception_priority: u8,
    /// CPUs the control thread may run on (affinity); empty = any.
    pub control_cpus: Vec<usize>,
    /// CPUs the sensor thread may run on; empty = any.
    pub sensor_cpus: Vec<usize>,
    /// CPUs perception's worker pool may run on; empty = any.
    pub perception_cpus: Vec<usize>,
    /// Realtime clock: lock the process's memory (`mlockall`) where permitted.
    pub lock_memory: bool,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            duration_s: 20.0,
            clock: ClockMode::Realtime,
            control_rate_hz: 1000.0,
            realtime_priority: 80,
            sensor_priority: 70,
            perception_priority: 60,
            control_cpus: Vec::new(),
            sensor_cpus: Vec::new(),
            perception_cpus: Vec::new(),
            lock_memory: true,
        }
    }
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// URDF of the arm, relative to the working directory.
    pub urdf: PathBuf,
    /// Start (and held) joint configuration in radians.
    pub start_q_rad: [f64; 7],
    /// Cycles of delay between command and measured position in the simulated arm.
    pub backend_delay_cycles: u32,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            urdf: PathBuf::from("models/lwr4.urdf"),
            start_q_rad: [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0],
            backend_delay_cycles: 1,
        }
    }
}

/// `[faults]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// A depth result older than this (since capture) stops the arm, ms.
    pub stale_frame_ms: f64,
    /// Resume after a fault once its cause has been clear this long, ms; negative = never.
    pub resume_after_ms: f64,
    /// Realtime: this many control cycles in a row starting late (more than half a period
    /// after their deadline) raise a late-cycles fault; 0 = never.
    pub max_late_cycles: u32,
    /// Injected sensor stall: start time, seconds of session time (negative = none).
    pub inject_stall_start_s: f64,
    /// Injected sensor stall: length, seconds.
    pub inject_stall_duration_s: f64,
    /// Injected NaN depth frames: start time, seconds (negative = none).
    pub inject_nan_start_s: f64,
    /// Injected NaN depth frames: length, seconds.
    pub inject_nan_duration_s: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            stale_frame_ms: 150.0,
            resume_after_ms: 300.0,
            max_late_cycles: 10,
            inject_stall_start_s: -1.0,
            inject_stall_duration_s: 0.0,
            inject_nan_start_s: -1.0,
            inject_nan_duration_s: 0.0,
        }
    }
}

/// `[record]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// Record the session at all.
    pub enabled: bool,
    /// Output file; empty = `runs/<config name>-<clock>.mcap`.
    pub path: PathBuf,
    /// Bounded queue between the producers and the writer thread, records.
    pub queue_capacity: usize,
    /// Ground truth and measured joints are recorded every this many control cycles.
    pub every_n_cycles: u32,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            path: PathBuf::new(),
            queue_capacity: 8192,
            every_n_cycles: 1,
        }
    }
}

/// Loads `path`, applies `--set` overrides, validates.
pub fn load(path: &Path, overrides: &[String]) -> Result<Config> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    let name = path.display().to_string();
    let mut config = parse_str(&text, &name)?;
    if !overrides.is_empty() {
        let mut table: toml::Table =
            toml::from_str(&text).map_err(|e| toml_error(&name, &text, &e))?;
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        config = from_overridden(table, overrides)?;
    }
    validate(&config).with_context(|| format!("{name}: invalid config"))?;
    Ok(config)
}

/// Deserialises the file's table with the `--set` overrides applied; an error names the
/// offending key (the path serde was at) and the `--set` item that wrote it (or wrote below
/// it: an unknown key is reported at its table).
fn from_overridden(table: toml::Table, overrides: &[String]) -> Result<Config> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let key = e.path().to_string();
        let message = e.inner().message().replace('\n', " ");
        let item = overrides.iter().rev().find(|item| {
            override_key(item).is_some_and(|k| is_key_prefix(k, &key) || is_key_prefix(&key, k))
        });
        match (item, key.as_str()) {
            (Some(item), _) => anyhow!("--set {item}: key `{key}`: {message}"),
            (None, ".") => anyhow!("--set: {message}"),
            (None, _) => anyhow!("--set: key `{key}`: {message}"),
        }
    })
}

/// The dotted key of a `KEY=VALUE` item.
fn override_key(item: &str) -> Option<&str> {
    item.split_once('=').map(|(key, _)| key.trim())
}

/// `a.b` is a prefix of `a.b` and `a.b.c` (and of `a.b[2]`), not of `a.bc`.
fn is_key_prefix(prefix: &str, key: &str) -> bool {
    key.strip_prefix(prefix)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('.') || rest.starts_with('['))
}

/// Parses config text; errors name the file, line and key.
pub fn parse_str(text: &str, name: &str) -> Result<Config> {
    toml::from_str(text).map_err(|e| toml_error(name, text, &e))
}

fn toml_error(name: &str, text: &str, err: &toml::de::Error) -> anyhow::Error {
    let message = err.message().replace('\n', "; ");
    let Some(span) = err.span() else {
        return anyhow!("{name}: {message}");
    };
    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
    match key_at(text, span.start) {
        Some(key) => anyhow!("{name}:{line}: key `{key}`: {message}"),
        None => anyhow!("{name}:{line}: {message}"),
    }
}

/// The dotted key whose line holds byte `offset`, from the nearest `[table]` header above.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let start = text[..offset.min(text.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line = text[start..].lines().next()?.trim();
    let table = text[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && !l.starts_with("[["))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    if line.starts_with('[') {
        return Some(
            line.trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string(),
        );
    }
    let key = line.split('=').next()?.trim();
    if key.is_empty() {
        return table;
    }
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key.to_string(),
    })
}

/// Applies one `KEY=VALUE` (dotted key, TOML value; a bare word is taken as a string).
fn apply_override(table: &mut toml::Table, item: &str) -> Result<()> {
    let (key, value_text) = item
        .split_once('=')
        .ok_or_else(|| anyhow!("--set {item}: expected KEY=VALUE"))?;
    let key = key.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value_text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(value_text.to_string())),
        Err(_) => toml::Value::String(value_text.trim().to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let Some((last, tables)) = parts.split_last() else {
        bail!("--set {item}: empty key");
    };
    let mut node = table;
    for part in tables {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| anyhow!("--set {item}: `{part}` is not a table"))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

/// Range checks serde cannot express.
fn validate(c: &Config) -> Result<()> {
    let positive = [
        ("session.duration_s", c.session.duration_s),
        ("session.control_rate_hz", c.session.control_rate_hz),
        ("perception.rho_m", c.perception.rho_m),
        ("perception.alpha", c.perception.alpha),
        ("perception.v_max_m_s", c.perception.v_max_m_s),
        (
            "perception.robot_max_speed_m_s",
            c.perception.robot_max_speed_m_s,
        ),
        ("faults.stale_frame_ms", c.faults.stale_frame_ms),
        ("control.max_task_speed_m_s", c.control.max_task_speed_m_s),
        ("control.max_point_speed_m_s", c.control.max_point_speed_m_s),
    ];
    for (key, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            bail!("key `{key}` must be a finite number > 0, got {value}");
        }
    }
    for (key, priority) in [
        ("session.realtime_priority", c.session.realtime_priority),
        ("session.sensor_priority", c.session.sensor_priority),
        ("session.perception_priority", c.session.perception_priority),
    ] {
        if priority > 99 {
            bail!("key `{key}` must be 0 to 99, got {priority}");
        }
    }
    if c.session.control_rate_hz > 10_000.0 {
        bail!("key `session.control_rate_hz` must be at most 10000 Hz");
    }
    let v = &c.trajectory.max_velocity_rad_s;
    if !v.is_empty() && v.len() != 7 {
        bail!("key `trajectory.max_velocity_rad_s` must have 7 values or be empty");
    }
    if c.record.queue_capacity == 0 || c.record.every_n_cycles == 0 {
        bail!("keys `record.queue_capacity` and `record.every_n_cycles` must be > 0");
    }
    if c.robot.start_q_rad.iter().any(|q| !q.is_finite()) {
        bail!("key `robot.start_q_rad` must be finite");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let err = parse_str("[session]\nduration_s = 1.0\nfoo = 2\n", "x.toml").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("x.toml:3"), "{text}");
        assert!(text.contains("session.foo"), "{text}");
    }

    #[test]
    fn wrong_type_is_named_with_its_line() {
        let err = parse_str("[session]\n\nduration_s = \"long\"\n", "x.toml").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("x.toml:3"), "{text}");
        assert!(text.contains("session.duration_s"), "{text}");
    }

    #[test]
    fn override_replaces_a_nested_key() {
        let mut table: toml::Table = toml::from_str("[perception]\nrho_m = 0.4\n").unwrap();
        apply_override(&mut table, "perception.velocity_rotation=false").unwrap();
        apply_override(&mut table, "session.clock=lockstep").unwrap();
        let c = Config::deserialize(toml::Value::Table(table)).unwrap();
        assert!(!c.perception.velocity_rotation);
        assert_eq!(c.session.clock, ClockMode::Lockstep);
    }

    #[test]
    fn override_with_wrong_type_is_rejected() {
        let mut table = toml::Table::new();
        apply_override(&mut table, "session.duration_s=\"x\"").unwrap();
        assert!(Config::deserialize(toml::Value::Table(table)).is_err());
    }

    /// A bad `--set` value names its key, for keys at every depth and every type.
    #[test]
    fn override_errors_name_the_key() {
        let cases = [
            (
                "perception.velocity_rotation=\"yes\"",
                "perception.velocity_rotation",
            ),
            ("session.duration_s=\"long\"", "session.duration_s"),
            ("robot.start_q_rad=[0,0,0]", "robot.start_q_rad"),
            (
                "trajectory.max_jerk_rad_s3=[1,2,3,4,5,6,\"x\"]",
                "trajectory.max_jerk_rad_s3",
            ),
            (
                "control.table_avoidance.gain=true",
                "control.table_avoidance.gain",
            ),
            ("camera.width=-3", "camera.width"),
            ("perception.no_such_key=1", "perception"),
        ];
        for (item, key) in cases {
            let mut table: toml::Table =
                toml::from_str("[session]\nclock = \"lockstep\"\n").unwrap();
            let overrides = ["session.control_rate_hz=500".to_string(), item.to_string()];
            for o in &overrides {
                apply_override(&mut table, o).unwrap();
            }
            let text = from_overridden(table, &overrides).unwrap_err().to_string();
            assert!(text.contains(&format!("key `{key}")), "{item}: {text}");
            assert!(text.starts_with(&format!("--set {item}")), "{item}: {text}");
        }
    }

    #[test]
    fn key_prefix_is_by_whole_components() {
        assert!(is_key_prefix("a.b", "a.b"));
        assert!(is_key_prefix("a.b", "a.b.c"));
        assert!(is_key_prefix("a.b", "a.b[2]"));
        assert!(!is_key_prefix("a.b", "a.bc"));
        assert!(!is_key_prefix("a.b.c", "a.b"));
    }
}
