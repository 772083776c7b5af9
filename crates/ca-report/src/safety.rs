//! `safety.png` (issue 18): speed and separation monitoring over time from `/ca/safety`:
//! per recorded cycle the control point closest to its limit (smallest separation − S_p),
//! its separation and its protective separation distance S_p, with the cycles where an
//! approach was capped (reduced) or the arm was in a protective stop shaded. Drawn only for
//! recordings that have `/ca/safety` (SSM on).

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use crate::data::SessionData;
use crate::plots::{legend, legend_line, pe, shade, BLUE_C, FONT, ORANGE_C, RED_C, SIZE};
use crate::series::{finite_range, finite_runs, intervals};

/// `/ca/safety.state` codes (ca-record `SafetyStateRecord`).
const REDUCED: u8 = 2;
const PROTECTIVE_STOP: u8 = 3;

/// Draws `safety.png`; returns the line for summary.md, or `None` without `/ca/safety`.
pub fn draw(path: &Path, data: &SessionData) -> Result<Option<String>> {
    if data.safety.is_empty() {
        return Ok(None);
    }
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let t_max = data.end_s.max(1e-3);
    let separation: Vec<(f64, f64)> = data
        .safety
        .iter()
        .map(|s| (s.t_s, s.separation_m))
        .collect();
    let s_p: Vec<(f64, f64)> = data
        .safety
        .iter()
        .map(|s| (s.t_s, s.protective_m))
        .collect();
    let (lo, hi) = finite_range(separation.iter().chain(&s_p).map(|p| p.1)).unwrap_or((0.0, 1.0));
    let (y_min, y_max) = (lo.min(0.0) - 0.05, hi.max(0.1) * 1.05);
    let mut chart = ChartBuilder::on(&root)
        .caption("Speed and separation monitoring (ISO/TS 15066)", (FONT, 30))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_max, y_min..y_max)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc("session time [s]")
        .y_desc("distance [m]")
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()
        .map_err(pe)?;
    let state_spans = |code: u8| intervals(data.safety.iter().map(|s| (s.t_s, s.state == code)));
    let reduced = state_spans(REDUCED);
    let stopped = state_spans(PROTECTIVE_STOP);
    let y = (y_min, y_max);
    shade(
        &mut chart,
        &reduced,
        y,
        ORANGE_C.mix(0.25),
        "reduced (approach capped)",
    )?;
    shade(&mut chart, &stopped, y, RED_C.mix(0.25), "protective stop")?;
    for (points, color, label) in [
        (&separation, BLUE_C, "separation (perceived distance)"),
        (&s_p, RED_C, "protective separation distance S_p"),
    ] {
        let mut labelled = false;
        for run in finite_runs(points) {
            let s = chart
                .draw_series(LineSeries::new(run, color.stroke_width(2)))
                .map_err(pe)?;
            if !std::mem::replace(&mut labelled, true) {
                s.label(label).legend(legend_line(color));
            }
        }
    }
    legend!(chart, SeriesLabelPosition::UpperRight);
    root.present().map_err(pe)?;
    let total = |spans: &[(f64, f64)]| spans.iter().fold(0.0, |acc, (a, b)| acc + (b - a));
    Ok(Some(format!(
        "`safety.png`: separation and S_p of the control point closest to its limit, per \
         recorded cycle; reduced {:.2} s (orange), protective stop {:.2} s in {} stop{} (red).",
        total(&reduced),
        total(&stopped),
        stopped.len(),
        if stopped.len() == 1 { "" } else { "s" }
    )))
}
