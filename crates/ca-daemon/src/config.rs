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
    /// Further simulated Kinects, cameras 1, 2, … (`[camera]` is camera 0), each a whole
    /// `[camera]`-like table with its own intrinsics, pose, rate, phase and noise seed
    /// (issue 17). Empty: one camera.
    pub extra_cameras: Vec<ca_sim::KinectConfig>,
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
    /// The Foxglove live view (issue 16).
    pub live: crate::live::LiveConfig,
    /// Speed and separation monitoring (ISO/TS 15066, issue 18).
    pub safety: ca_control::SafetyConfig,
    /// The ROS 2 node (`ca-daemon node` / `sim-node`; config/node.toml).
    pub ros2: ca_ros2::Ros2Config,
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
    /// Realtime clock: count the allocations the control thread makes after its first second
    /// (a counting global allocator, in the normal build) and report them in the summary as
    /// `control_thread_allocations` (0 is the contract).
    pub count_allocations: bool,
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
            count_allocations: false,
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

/// Largest `session.duration_s`, s (116 days; every session time in ns fits a `u64` with
/// room to spare).
const MAX_DURATION_S: f64 = 1e7;

/// Largest duration in ms of a fault key (`faults.*_ms`, `perception.lockstep_latency_ms`):
/// 10⁷ ms, so that it converted to ns and added to a session time stays far from `u64::MAX`.
const MAX_DELAY_MS: f64 = 1e7;

/// Largest `record.queue_capacity`: the queue allocates its slots up front.
const MAX_QUEUE_RECORDS: usize = 1 << 20;

/// Range checks serde cannot express: every numeric key with a meaningful range, the key
/// named in the error. The scene, human, ball, control points and table avoidance are
/// checked by ca-sim and ca-kin where they are built (errors name their keys too), and the
/// velocity limits against the URDF by [`check_against_urdf`].
pub(crate) fn validate(c: &Config) -> Result<()> {
    check_session(c)?;
    c.camera.validate()?;
    check_extra_cameras(c)?;
    check_perception(&c.perception)?;
    check_control(&c.control)?;
    check_trajectory(&c.trajectory)?;
    check_faults(&c.faults)?;
    c.live.validate()?;
    check_safety(&c.safety)?;
    if c.record.queue_capacity == 0 || c.record.queue_capacity > MAX_QUEUE_RECORDS {
        bail!(
            "key `record.queue_capacity` must be 1 to {MAX_QUEUE_RECORDS}, got {}",
            c.record.queue_capacity
        );
    }
    if c.record.every_n_cycles == 0 {
        bail!("key `record.every_n_cycles` must be > 0");
    }
    c.ros2
        .validate(c.session.control_rate_hz)
        .map_err(|e| anyhow!(e))?;
    Ok(())
}

/// How a key's lower bound is meant.
#[derive(Clone, Copy)]
enum Low {
    /// `value > bound`.
    Above(f64),
    /// `value >= bound`.
    AtLeast(f64),
}

/// `value` finite, above `low` and at most `high`; else an error naming `key`.
fn check_range(key: &str, value: f64, low: Low, high: f64) -> Result<()> {
    let ok_low = match low {
        Low::Above(b) => value > b,
        Low::AtLeast(b) => value >= b,
    };
    if value.is_finite() && ok_low && value <= high {
        return Ok(());
    }
    let mut bounds = Vec::new();
    match low {
        Low::Above(b) => bounds.push(format!("> {b:?}")),
        Low::AtLeast(b) if b > f64::MIN => bounds.push(format!(">= {b:?}")),
        Low::AtLeast(_) => {}
    }
    if high < f64::MAX {
        bounds.push(format!("<= {high:?}"));
    }
    let bounds = if bounds.is_empty() {
        String::new()
    } else {
        format!(" {}", bounds.join(" and "))
    };
    // `{:?}`: 1e300 prints as such, not as 301 digits.
    bail!("key `{key}` must be a finite number{bounds}, got {value:?}");
}

const POSITIVE: Low = Low::Above(0.0);
const NON_NEGATIVE: Low = Low::AtLeast(0.0);
const ANY: Low = Low::AtLeast(f64::MIN);

fn check_all(keys: &[(&str, f64, Low, f64)]) -> Result<()> {
    keys.iter()
        .try_for_each(|&(key, value, low, high)| check_range(key, value, low, high))
}

fn check_session(c: &Config) -> Result<()> {
    let s = &c.session;
    check_all(&[
        ("session.duration_s", s.duration_s, POSITIVE, MAX_DURATION_S),
        // At least 1 Hz: the period (ns) then fits easily; at most 10 kHz.
        (
            "session.control_rate_hz",
            s.control_rate_hz,
            Low::AtLeast(1.0),
            10_000.0,
        ),
    ])?;
    for (key, priority) in [
        ("session.realtime_priority", s.realtime_priority),
        ("session.sensor_priority", s.sensor_priority),
        ("session.perception_priority", s.perception_priority),
    ] {
        if priority > 99 {
            bail!("key `{key}` must be 0 to 99, got {priority}");
        }
    }
    if let Some(j) = c.robot.start_q_rad.iter().position(|q| !q.is_finite()) {
        bail!(
            "key `robot.start_q_rad` must be finite, got {} at joint {j}",
            c.robot.start_q_rad[j]
        );
    }
    Ok(())
}

fn check_perception(p: &PerceptionConfig) -> Result<()> {
    const MAX: f64 = f64::MAX;
    check_all(&[
        ("perception.rho_m", p.rho_m, POSITIVE, MAX),
        ("perception.alpha", p.alpha, POSITIVE, MAX),
        ("perception.v_max_m_s", p.v_max_m_s, POSITIVE, MAX),
        (
            "perception.self_filter_margin_m",
            p.self_filter_margin_m,
            NON_NEGATIVE,
            MAX,
        ),
        (
            "perception.support_plane_z_m",
            p.support_plane_z_m,
            ANY,
            MAX,
        ),
        (
            "perception.min_valid_fraction",
            p.min_valid_fraction,
            NON_NEGATIVE,
            1.0,
        ),
        (
            "perception.robot_max_speed_m_s",
            p.robot_max_speed_m_s,
            POSITIVE,
            MAX,
        ),
        (
            "perception.velocity_filter_time_constant_s",
            p.velocity_filter_time_constant_s,
            NON_NEGATIVE,
            MAX,
        ),
        (
            "perception.velocity_jump_gate_m",
            p.velocity_jump_gate_m,
            POSITIVE,
            MAX,
        ),
        (
            "perception.lockstep_latency_ms",
            p.lockstep_latency_ms,
            NON_NEGATIVE,
            MAX_DELAY_MS,
        ),
        (
            "perception.max_invalid_window_fraction",
            p.max_invalid_window_fraction,
            NON_NEGATIVE,
            1.0,
        ),
        (
            "perception.distance_rate_hz",
            p.distance_rate_hz,
            NON_NEGATIVE,
            MAX_RATE_HZ,
        ),
        (
            "perception.multi_camera_distance_rate_hz",
            p.multi_camera_distance_rate_hz,
            NON_NEGATIVE,
            MAX_RATE_HZ,
        ),
        (
            "perception.free_space_margin_m",
            p.free_space_margin_m,
            NON_NEGATIVE,
            10.0,
        ),
        (
            "perception.clearing_max_age_ms",
            p.clearing_max_age_ms,
            NON_NEGATIVE,
            MAX_DELAY_MS,
        ),
        (
            "perception.noise_margin_sigmas",
            p.noise_margin_sigmas,
            NON_NEGATIVE,
            20.0,
        ),
    ])
}

/// Largest `perception.distance_rate_hz`, Hz (anything at or above the control rate means
/// every cycle).
const MAX_RATE_HZ: f64 = 1e6;

/// `[[extra_cameras]]`: each camera checked like `[camera]`, the error naming its index;
/// at most `ca_depth::MAX_CAMERAS` cameras in all.
fn check_extra_cameras(c: &Config) -> Result<()> {
    if c.extra_cameras.len() + 1 > ca_depth::MAX_CAMERAS {
        bail!(
            "key `extra_cameras`: {} cameras in all, at most {}",
            c.extra_cameras.len() + 1,
            ca_depth::MAX_CAMERAS
        );
    }
    for (i, cam) in c.extra_cameras.iter().enumerate() {
        cam.validate()
            .with_context(|| format!("key `extra_cameras[{i}]` (camera {})", i + 1))?;
        cam.world_from_camera()
            .with_context(|| format!("key `extra_cameras[{i}]` (camera {})", i + 1))?;
    }
    Ok(())
}

fn check_control(c: &ControlConfig) -> Result<()> {
    const MAX: f64 = f64::MAX;
    check_all(&[
        (
            "control.position_gain_per_s",
            c.position_gain_per_s,
            NON_NEGATIVE,
            MAX,
        ),
        (
            "control.orientation_gain_per_s",
            c.orientation_gain_per_s,
            NON_NEGATIVE,
            MAX,
        ),
        (
            "control.max_task_speed_m_s",
            c.max_task_speed_m_s,
            POSITIVE,
            MAX,
        ),
        (
            "control.max_point_speed_m_s",
            c.max_point_speed_m_s,
            POSITIVE,
            MAX,
        ),
        (
            "control.max_task_angular_speed_rad_s",
            c.max_task_angular_speed_rad_s,
            POSITIVE,
            MAX,
        ),
        (
            "control.damping_lambda_max",
            c.damping_lambda_max,
            NON_NEGATIVE,
            MAX,
        ),
        ("control.damping_epsilon", c.damping_epsilon, POSITIVE, MAX),
        (
            "control.posture_gain_per_s",
            c.posture_gain_per_s,
            NON_NEGATIVE,
            MAX,
        ),
        (
            "control.body_repulsion_scale",
            c.body_repulsion_scale,
            NON_NEGATIVE,
            1.0,
        ),
        ("control.point_min_height_m", c.point_min_height_m, ANY, MAX),
        (
            "control.point_height_gain_per_s",
            c.point_height_gain_per_s,
            NON_NEGATIVE,
            MAX,
        ),
    ])
}

/// Every limit finite and > 0, 7 velocities (or none: the URDF's).
fn check_trajectory(t: &TrajectoryConfig) -> Result<()> {
    let v = &t.max_velocity_rad_s;
    if !v.is_empty() && v.len() != 7 {
        bail!(
            "key `trajectory.max_velocity_rad_s` must have 7 values or be empty, got {}",
            v.len()
        );
    }
    let limits = [
        ("trajectory.max_velocity_rad_s", v.as_slice()),
        (
            "trajectory.max_acceleration_rad_s2",
            &t.max_acceleration_rad_s2,
        ),
        ("trajectory.max_jerk_rad_s3", &t.max_jerk_rad_s3),
    ];
    for (key, values) in limits {
        for (j, &value) in values.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                bail!(
                    "key `{key}` must be finite and > 0 for every joint, got {value:?} at joint {j}"
                );
            }
        }
    }
    Ok(())
}

fn check_faults(f: &FaultConfig) -> Result<()> {
    const MAX: f64 = f64::MAX;
    check_all(&[
        (
            "faults.stale_frame_ms",
            f.stale_frame_ms,
            POSITIVE,
            MAX_DELAY_MS,
        ),
        // Negative = never resume.
        (
            "faults.resume_after_ms",
            f.resume_after_ms,
            ANY,
            MAX_DELAY_MS,
        ),
        (
            "faults.inject_stall_start_s",
            f.inject_stall_start_s,
            ANY,
            MAX,
        ),
        (
            "faults.inject_stall_duration_s",
            f.inject_stall_duration_s,
            NON_NEGATIVE,
            MAX,
        ),
        ("faults.inject_nan_start_s", f.inject_nan_start_s, ANY, MAX),
        (
            "faults.inject_nan_duration_s",
            f.inject_nan_duration_s,
            NON_NEGATIVE,
            MAX,
        ),
    ])
}

fn check_safety(s: &ca_control::SafetyConfig) -> Result<()> {
    check_all(&[
        // Above 10 m/s no person walks; 0 would switch the main term off.
        ("safety.human_speed_m_s", s.human_speed_m_s, POSITIVE, 10.0),
        (
            "safety.measured_speed_floor_m_s",
            s.measured_speed_floor_m_s,
            NON_NEGATIVE,
            10.0,
        ),
        (
            "safety.extra_reaction_time_ms",
            s.extra_reaction_time_ms,
            NON_NEGATIVE,
            MAX_DELAY_MS,
        ),
        // ISO 13855's C = 8·(d − 14) mm holds for 14 < d ≤ 40 mm.
        (
            "safety.detection_capability_mm",
            s.detection_capability_mm,
            Low::AtLeast(14.0),
            40.0,
        ),
        (
            "safety.robot_uncertainty_m",
            s.robot_uncertainty_m,
            NON_NEGATIVE,
            1.0,
        ),
    ])
}

/// The checks that need the arm: explicit velocity limits at most the URDF's.
pub(crate) fn check_against_urdf(c: &Config, chain: &ca_kin::Chain) -> Result<()> {
    let urdf = chain.max_velocity_rad_s();
    for (j, (&v, &max)) in c
        .trajectory
        .max_velocity_rad_s
        .iter()
        .zip(&urdf)
        .enumerate()
    {
        if v > max {
            bail!(
                "key `trajectory.max_velocity_rad_s` must not exceed the URDF's limit: \
                 joint {j} has {v} rad/s, {} allows {max} rad/s",
                c.robot.urdf.display()
            );
        }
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

    /// Each bad value, given as TOML text, is rejected by `validate` with its key named;
    /// the defaults pass. Includes the inputs of issue 20: a jerk limit of 0 (the realtime
    /// hang), `perception.lockstep_latency_ms = 1e300` (an overflow) and
    /// `record.every_n_cycles = 0` (a division by zero in replay).
    #[test]
    fn every_out_of_range_key_is_named() {
        validate(&Config::default()).unwrap();
        // "table.key = value" (several joined by "; "); the first key must be named.
        let cases = [
            "trajectory.max_jerk_rad_s3 = [0, 60, 70, 70, 100, 100, 100]",
            "trajectory.max_jerk_rad_s3 = [60, 60, 70, 70, 100, 100, inf]",
            "trajectory.max_acceleration_rad_s2 = [6, 6, 7, -7, 10, 10, 10]",
            "trajectory.max_velocity_rad_s = [1, 1, 1, 1, 1, 1]",
            "trajectory.max_velocity_rad_s = [1, 1, 1, nan, 1, 1, 1]",
            "perception.lockstep_latency_ms = 1e300",
            "perception.lockstep_latency_ms = -1.0",
            "perception.min_valid_fraction = 1.5",
            "perception.self_filter_margin_m = -0.1",
            "perception.velocity_jump_gate_m = 0.0",
            "perception.velocity_filter_time_constant_s = nan",
            "perception.support_plane_z_m = inf",
            "perception.noise_margin_sigmas = -1.0",
            "perception.noise_margin_sigmas = 25.0",
            "control.body_repulsion_scale = 2.0",
            "control.damping_epsilon = 0.0",
            "control.position_gain_per_s = -1.0",
            "control.max_task_angular_speed_rad_s = 0.0",
            "faults.stale_frame_ms = 1e300",
            "faults.resume_after_ms = 1e300",
            "faults.inject_nan_duration_s = -1.0",
            "faults.inject_stall_start_s = nan",
            "record.every_n_cycles = 0",
            "record.queue_capacity = 0",
            "record.queue_capacity = 1000000000000",
            "session.duration_s = 1e300",
            "session.control_rate_hz = 1e-300",
            "session.realtime_priority = 100",
            "session.perception_priority = 100",
            "control.max_point_speed_m_s = 0.0",
            "perception.max_invalid_window_fraction = 1.5",
            "perception.distance_rate_hz = -1.0",
            "perception.distance_rate_hz = nan",
            "perception.distance_rate_hz = 1e300",
            "perception.multi_camera_distance_rate_hz = -1.0",
            "perception.multi_camera_distance_rate_hz = nan",
            "robot.start_q_rad = [0, 0, 0, inf, 0, 0, 0]",
            "camera.width = 32768; camera.height = 32768",
            "camera.rate_hz = 1e-300",
            "camera.fx = nan",
            "camera.axial_sigma_quad_per_m = -0.1",
            "safety.human_speed_m_s = 0.0",
            "safety.measured_speed_floor_m_s = -1.0",
            "safety.extra_reaction_time_ms = nan",
            "safety.detection_capability_mm = 50.0",
            "safety.robot_uncertainty_m = -0.01",
        ];
        for case in cases {
            let mut text = String::new();
            let mut last_table = "";
            for item in case.split("; ") {
                let (key, value) = item.split_once(" = ").unwrap();
                let (table, name) = key.split_once('.').unwrap();
                if table != last_table {
                    text.push_str(&format!("[{table}]\n"));
                    last_table = table;
                }
                text.push_str(&format!("{name} = {value}\n"));
            }
            let key = case.split(" = ").next().unwrap();
            let config = parse_str(&text, "x.toml").unwrap();
            let err = format!("{:#}", validate(&config).unwrap_err());
            assert!(err.contains(key), "{case:?}: {err}");
        }
    }
}
