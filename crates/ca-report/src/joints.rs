//! `joints.png`: joint positions and velocities against the model's limits.
//!
//! With limits, each joint is drawn as a fraction of its limit (position: −100 % = lower
//! limit, +100 % = upper limit; velocity: ±100 % = ±max velocity), so seven joints with
//! different ranges share one axis and the distance to every limit reads at a glance;
//! the legend gives each joint's limits in degrees. Without a model the values are drawn
//! in degrees and deg/s, and the picture says that limits are missing.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::data::{JointSample, SessionData};
use super::plots::{legend, legend_line, note, pe, FONT, RED_C, SIZE};
use super::series::{finite_range, finite_runs};

/// One colour per joint (A1..A7).
const COLORS: [RGBColor; 7] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// Joint limits from the URDF, rad and rad/s.
pub struct Limits {
    /// Lower position limits, rad.
    pub min_rad: [f64; 7],
    /// Upper position limits, rad.
    pub max_rad: [f64; 7],
    /// Velocity limits, rad/s.
    pub max_velocity_rad_s: [f64; 7],
}

struct Panel<'a> {
    title: &'a str,
    unit: &'a str,
    value: fn(&JointSample, usize) -> f64,
    /// Maps a value of joint j to the plotted value (percent of limit, or degrees).
    scale: Box<dyn Fn(f64, usize) -> f64 + 'a>,
    legend: Box<dyn Fn(usize) -> String + 'a>,
}

/// Draws the picture; returns the line for summary.md.
pub fn draw(path: &Path, data: &SessionData, limits: Option<&Limits>) -> Result<String> {
    let root = BitMapBackend::new(path, (SIZE.0, SIZE.1 + 300)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (title, body) = root.split_vertically(60);
    let heading = match limits {
        Some(_) => {
            "Arm joints against their limits (measured: solid; commanded: light, underneath)"
        }
        None => "Arm joints (limits unavailable: arm model not loaded)",
    };
    super::plots::heading(&title, heading)?;
    if data.measured.is_empty() && data.command.is_empty() {
        note(&body, "no joint states in the recording")?;
        root.present().map_err(pe)?;
        return Ok("`joints.png`: not drawn, the recording has no joint states.".into());
    }
    let deg = 180.0 / std::f64::consts::PI;
    let panels = match limits {
        Some(l) => [
            Panel {
                title: "position",
                unit: "position / limit [%]",
                value: |s, j| s.position_rad[j],
                scale: Box::new(move |v, j| {
                    let mid = 0.5 * (l.max_rad[j] + l.min_rad[j]);
                    let half = 0.5 * (l.max_rad[j] - l.min_rad[j]);
                    100.0 * (v - mid) / half.max(1e-9)
                }),
                legend: Box::new(move |j| {
                    format!(
                        "A{} ({:.0}°…{:.0}°)",
                        j + 1,
                        l.min_rad[j] * deg,
                        l.max_rad[j] * deg
                    )
                }),
            },
            Panel {
                title: "velocity",
                unit: "velocity / limit [%]",
                value: |s, j| s.velocity_rad_s[j],
                scale: Box::new(move |v, j| 100.0 * v / l.max_velocity_rad_s[j].max(1e-9)),
                legend: Box::new(move |j| {
                    format!("A{} (±{:.0}°/s)", j + 1, l.max_velocity_rad_s[j] * deg)
                }),
            },
        ],
        None => [
            Panel {
                title: "position",
                unit: "position [deg]",
                value: |s, j| s.position_rad[j],
                scale: Box::new(move |v, _| v * deg),
                legend: Box::new(|j| format!("A{}", j + 1)),
            },
            Panel {
                title: "velocity",
                unit: "velocity [deg/s]",
                value: |s, j| s.velocity_rad_s[j],
                scale: Box::new(move |v, _| v * deg),
                legend: Box::new(|j| format!("A{}", j + 1)),
            },
        ],
    };
    let areas = body.split_evenly((2, 1));
    // A backend that reports no velocities (zeros or empty): draw the commanded ones solid.
    let measured_velocity = data
        .measured
        .iter()
        .any(|s| s.velocity_rad_s.iter().any(|v| v.is_finite() && *v != 0.0));
    let mut peaks = Vec::new();
    for (k, (area, panel)) in areas.iter().zip(&panels).enumerate() {
        let (solid, light, note) = if k == 1 && !measured_velocity {
            (
                &data.command[..],
                None,
                Some("commanded (/joint_states has no velocities)"),
            )
        } else {
            (&data.measured[..], Some(&data.command[..]), None)
        };
        peaks.push(draw_panel(
            area,
            (solid, light, note),
            data.end_s,
            panel,
            limits.is_some(),
        )?);
    }
    root.present().map_err(pe)?;
    Ok(match limits {
        Some(_) => format!(
            "`joints.png`: joint positions and velocities (measured and commanded) as a \
             fraction of their URDF limits; closest to a position limit {:.0} % of the \
             half-range, fastest {:.0} % of a velocity limit.",
            peaks[0], peaks[1]
        ),
        None => "`joints.png`: joint positions and velocities in degrees; limits not drawn \
                 (arm model unavailable, see notes)."
            .into(),
    })
}

/// One panel; returns the largest |plotted value| of the measured series.
/// (solid series, light series underneath, note on what the solid lines are).
type Sources<'a> = (
    &'a [JointSample],
    Option<&'a [JointSample]>,
    Option<&'a str>,
);

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    (solid, light, what): Sources<'_>,
    end_s: f64,
    panel: &Panel<'_>,
    with_limits: bool,
) -> Result<f64> {
    let series = |samples: &[JointSample], j: usize| -> Vec<(f64, f64)> {
        samples
            .iter()
            .map(|s| (s.t_s, (panel.scale)((panel.value)(s, j), j)))
            .collect()
    };
    let all: Vec<Vec<(f64, f64)>> = (0..7).map(|j| series(solid, j)).collect();
    let commands: Vec<Vec<(f64, f64)>> = (0..7)
        .map(|j| light.map_or_else(Vec::new, |l| series(l, j)))
        .collect();
    let range = finite_range(all.iter().chain(&commands).flatten().map(|p| p.1));
    let peak = range.map_or(0.0, |(lo, hi)| lo.abs().max(hi.abs()));
    let (y0, y1) = if with_limits {
        (-115.0, 115.0)
    } else {
        let (lo, hi) = range.unwrap_or((-1.0, 1.0));
        let pad = 0.1 * (hi - lo).max(1.0);
        (lo - pad, hi + pad)
    };
    let t_max = end_s.max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_max * 1.32, y0..y1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc("session time [s]")
        .y_desc(panel.unit)
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .x_label_formatter(&|t| {
            if *t <= t_max {
                format!("{t:.1}")
            } else {
                String::new()
            }
        })
        .draw()
        .map_err(pe)?;
    if with_limits {
        for y in [100.0, -100.0] {
            let beyond = if y > 0.0 { (y, y1) } else { (y0, y) };
            chart
                .draw_series([Rectangle::new(
                    [(0.0, beyond.0), (t_max, beyond.1)],
                    RED_C.mix(0.12).filled(),
                )])
                .map_err(pe)?;
            chart
                .draw_series(LineSeries::new(
                    [(0.0, y), (t_max, y)],
                    RED_C.stroke_width(2),
                ))
                .map_err(pe)?;
        }
        let label = match what {
            Some(w) => format!("{} limit  ·  solid: {w}", panel.title),
            None => format!("{} limit", panel.title),
        };
        chart
            .draw_series([Text::new(
                label,
                (0.01 * t_max, 108.0),
                (FONT, 18).into_font().color(&RED_C),
            )])
            .map_err(pe)?;
    }
    for j in 0..7 {
        let color = COLORS[j];
        for run in finite_runs(&commands[j]) {
            chart
                .draw_series(LineSeries::new(run, color.mix(0.35).stroke_width(5)))
                .map_err(pe)?;
        }
        let mut labelled = false;
        for run in finite_runs(&all[j]) {
            let s = chart
                .draw_series(LineSeries::new(run, color.stroke_width(2)))
                .map_err(pe)?;
            if !std::mem::replace(&mut labelled, true) {
                s.label((panel.legend)(j)).legend(legend_line(color));
            }
        }
    }
    legend!(chart, SeriesLabelPosition::UpperRight);
    Ok(peak)
}
