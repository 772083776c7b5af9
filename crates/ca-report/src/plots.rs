//! The time-series pictures: `distance.png` and `repulsion.png` (joints in `joints.rs`).

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::SessionData;
use super::series::{argmin, finite_range, finite_runs, intervals};

/// Picture size of the time-series plots, pixels.
pub const SIZE: (u32, u32) = (1400, 700);
/// Largest distance drawn in `distance.png` (at least 2.5 ρ), m: the plot is about the
/// approach, farther values leave a gap (said in the legend).
const Y_CAP_M: f64 = 1.0;
/// Font family of every label: DejaVu Sans, embedded in the binary ([`register_font`]), so
/// no system font library is used and the pictures are the same bytes on any machine.
pub const FONT: &str = "ca-dejavu-sans";

/// The shipped font (`assets/fonts/`, licence beside it).
const FONT_TTF: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/fonts/DejaVuSans.ttf"
));

/// Registers [`FONT`] with plotters (once per process; later calls are no-ops). Drawing text
/// in an unregistered family fails, so the report calls this before its first picture.
pub fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_TTF).is_ok());
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded font {FONT} could not be loaded"))
    }
}

pub const BLUE_C: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE_C: RGBColor = RGBColor(255, 127, 14);
pub const GREEN_C: RGBColor = RGBColor(44, 160, 44);
pub const RED_C: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE_C: RGBColor = RGBColor(148, 103, 189);
pub const GREY_C: RGBColor = RGBColor(110, 110, 110);

/// Maps any plotters error into anyhow (its error types are generic over the backend).
pub fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// Draws the legend box of `chart`.
macro_rules! legend {
    ($chart:expr, $pos:expr) => {
        $chart
            .configure_series_labels()
            .position($pos)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.5))
            .label_font((FONT, 18))
            .margin(12)
            .draw()
            .map_err(pe)?
    };
}
pub(crate) use legend;

/// A legend entry: a short thick line in `color`.
pub fn legend_line(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 28, y)], color.stroke_width(4))
}

/// A heading centred in `area` (a strip above the charts).
pub fn heading(area: &DrawingArea<BitMapBackend<'_>, Shift>, text: &str) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    let style =
        TextStyle::from((FONT, 30).into_font()).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    area.draw_text(text, &style, (w as i32 / 2, h as i32 / 2 + 4))
        .map_err(pe)
}

/// "no data" text in the middle of `area`.
pub fn note(area: &DrawingArea<BitMapBackend<'_>, Shift>, text: &str) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    let style = TextStyle::from((FONT, 22).into_font()).color(&GREY_C).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ),
    );
    area.draw_text(text, &style, (w as i32 / 2, h as i32 / 2))
        .map_err(pe)
}

/// `distance.png`; returns the line for summary.md.
pub fn distance(path: &Path, data: &SessionData, rho_m: f64) -> Result<String> {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let t_max = data.end_s.max(1e-3);
    let perceived_min = argmin(&data.perceived);
    let truth_min = argmin(&data.truth);
    let lo = finite_range(
        [perceived_min, truth_min]
            .into_iter()
            .flatten()
            .map(|p| p.1),
    )
    .map_or(0.0, |r| r.0)
    .min(0.0);
    let truth_hi = finite_range(data.truth.iter().map(|p| p.1)).map_or(0.0, |r| r.1);
    let cap = Y_CAP_M.max(2.5 * rho_m);
    let y_max = (2.5 * rho_m).max(1.05 * truth_hi.min(cap));
    let y_min = lo - 0.05 * (y_max - lo);
    let clamp = |v: f64| v.max(y_min);
    let shown = |points: &[(f64, f64)]| -> Vec<(f64, f64)> {
        points
            .iter()
            .map(|&(t, v)| (t, if v > y_max { f64::NAN } else { v }))
            .collect()
    };
    let caption = format!(
        "Robot–obstacle distance  ·  {} collision{}",
        data.collision_events,
        if data.collision_events == 1 { "" } else { "s" }
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, (FONT, 30))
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
    // Contact (0 m) and the surveillance distance ρ.
    chart
        .draw_series(LineSeries::new(
            [(0.0, 0.0), (t_max, 0.0)],
            BLACK.mix(0.6).stroke_width(1),
        ))
        .map_err(pe)?;
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, rho_m), (t_max, rho_m)],
            12,
            8,
            RED_C.mix(0.8).stroke_width(2),
        ))
        .map_err(pe)?
        .label(format!("ρ = {rho_m:.2} m (surveillance distance)"))
        .legend(legend_line(RED_C));
    let mut labelled = false;
    for run in finite_runs(&shown(&data.truth)) {
        let s = chart
            .draw_series(LineSeries::new(
                run.into_iter().map(|(t, v)| (t, clamp(v))),
                GREEN_C.stroke_width(2),
            ))
            .map_err(pe)?;
        if !std::mem::replace(&mut labelled, true) {
            let far = if truth_hi > y_max {
                format!(", > {y_max:.2} m not drawn")
            } else {
                String::new()
            };
            s.label(format!("ground truth (robot geometry ↔ human/ball{far})"))
                .legend(legend_line(GREEN_C));
        }
    }
    let mut labelled = false;
    for run in finite_runs(&data.perceived) {
        let points = run.iter().map(|&(t, v)| (t, clamp(v)));
        chart
            .draw_series(LineSeries::new(points.clone(), BLUE_C.stroke_width(3)))
            .map_err(pe)?;
        let s = chart
            .draw_series(points.map(|p| Circle::new(p, 3, BLUE_C.filled())))
            .map_err(pe)?;
        if !std::mem::replace(&mut labelled, true) {
            s.label("perceived (min over control points, per frame)")
                .legend(legend_line(BLUE_C));
        }
    }
    if !data.collision_times.is_empty() {
        let truth_at = |t: f64| {
            let i = data.truth.partition_point(|p| p.0 < t);
            data.truth.get(i).map_or(0.0, |p| clamp(p.1))
        };
        chart
            .draw_series(
                data.collision_times
                    .iter()
                    .step_by((data.collision_times.len() / 200).max(1))
                    .map(|&t| Cross::new((t, truth_at(t)), 7, RED_C.stroke_width(3))),
            )
            .map_err(pe)?
            .label("collision (ground truth)")
            .legend(|(x, y)| Cross::new((x + 14, y), 7, RED_C.stroke_width(3)));
    }
    for (p, color, what) in [
        (perceived_min, BLUE_C, "perceived min"),
        (truth_min, GREEN_C, "true min"),
    ] {
        let Some((t, v)) = p else { continue };
        let at = (t, clamp(v));
        let left = t > 0.7 * t_max;
        let offset = if left { (-330, 10) } else { (12, 6) };
        chart
            .draw_series([EmptyElement::at(at)
                + Circle::new((0, 0), 8, color.stroke_width(3))
                + Text::new(
                    format!("{what} {v:.3} m at {t:.2} s"),
                    offset,
                    (FONT, 18).into_font().color(&color),
                )])
            .map_err(pe)?;
    }
    legend!(chart, SeriesLabelPosition::UpperRight);
    root.present().map_err(pe)?;
    let fmt =
        |p: Option<(f64, f64)>| p.map_or("none".into(), |(t, v)| format!("{v:.3} m at {t:.2} s"));
    Ok(format!(
        "`distance.png`: minimum perceived control-point distance (per frame) and ground-truth \
         robot–obstacle distance over time, ρ = {rho_m:.2} m dashed, collisions as red crosses \
         (perceived min {}, true min {}).",
        fmt(perceived_min),
        fmt(truth_min)
    ))
}

/// Shades `spans` (t0, t1) over the full height of `chart` in `color`.
pub(crate) fn shade<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    spans: &[(f64, f64)],
    y: (f64, f64),
    color: RGBAColor,
    label: &str,
) -> Result<()> {
    if spans.is_empty() {
        return Ok(());
    }
    let min_w = 0.002 * chart.x_range().end;
    chart
        .draw_series(
            spans
                .iter()
                .map(|&(a, b)| Rectangle::new([(a, y.0), (b.max(a + min_w), y.1)], color.filled())),
        )
        .map_err(|e| anyhow!("drawing failed: {e}"))?
        .label(label.to_string())
        .legend(move |(x, yy)| Rectangle::new([(x, yy - 7), (x + 28, yy + 7)], color.filled()));
    Ok(())
}

/// `repulsion.png`: repulsive speed at the end effector (top) and tool displacement (bottom).
pub fn repulsion(path: &Path, data: &SessionData) -> Result<String> {
    let root = BitMapBackend::new(path, (SIZE.0, SIZE.1 + 200)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let (title, body) = root.split_vertically(60);
    heading(
        &title,
        "Repulsion at the end effector and tool displacement",
    )?;
    let panels = body.split_evenly((2, 1));
    if data.control.is_empty() {
        note(
            &body,
            "no /ca/control_state in the recording: repulsion and tool displacement not drawn",
        )?;
        root.present().map_err(pe)?;
        return Ok("`repulsion.png`: not drawn, the recording has no /ca/control_state.".into());
    }
    let t_max = data.end_s.max(1e-3);
    let hold = intervals(data.control.iter().map(|c| (c.t_s, c.hold)));
    let faults: Vec<(f64, f64)> = if data.fault_intervals.is_empty() {
        intervals(data.control.iter().map(|c| (c.t_s, c.fault_bits != 0)))
    } else {
        data.fault_intervals.iter().map(|f| (f.1, f.2)).collect()
    };
    let speed: Vec<(f64, f64)> = data
        .control
        .iter()
        .map(|c| (c.t_s, c.repulsive_speed_m_s))
        .collect();
    let disp_mm: Vec<(f64, f64)> = data
        .control
        .iter()
        .map(|c| (c.t_s, 1e3 * c.tool_displacement_m))
        .collect();
    let mut peaks = Vec::new();
    for (area, series, color, y_desc, label) in [
        (
            &panels[0],
            &speed,
            ORANGE_C,
            "repulsive speed [m/s]",
            "‖v_rep‖ at the end effector",
        ),
        (
            &panels[1],
            &disp_mm,
            PURPLE_C,
            "tool displacement [mm]",
            "tool distance from its held position",
        ),
    ] {
        let hi = finite_range(series.iter().map(|p| p.1)).map_or(0.0, |r| r.1);
        peaks.push(hi);
        let y = (
            0.0,
            (hi * 1.15).max(if y_desc.contains("mm") { 1.0 } else { 0.01 }),
        );
        let mut chart = ChartBuilder::on(area)
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t_max, y.0..y.1)
            .map_err(pe)?;
        chart
            .configure_mesh()
            .x_desc("session time [s]")
            .y_desc(y_desc)
            .label_style((FONT, 18))
            .axis_desc_style((FONT, 22))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.08))
            .draw()
            .map_err(pe)?;
        shade(&mut chart, &faults, y, RED_C.mix(0.15), "fault active")?;
        shade(
            &mut chart,
            &hold,
            y,
            GREY_C.mix(0.3),
            "arm held (fault stop)",
        )?;
        let mut labelled = false;
        for run in finite_runs(series) {
            let s = chart
                .draw_series(LineSeries::new(run, color.stroke_width(3)))
                .map_err(pe)?;
            if !std::mem::replace(&mut labelled, true) {
                s.label(label).legend(legend_line(color));
            }
        }
        legend!(chart, SeriesLabelPosition::UpperRight);
    }
    root.present().map_err(pe)?;
    Ok(format!(
        "`repulsion.png`: repulsive speed at the end effector (peak {:.3} m/s) and tool \
         displacement (peak {:.1} mm) over time; fault and hold intervals shaded ({} hold \
         interval{}).",
        peaks[0],
        peaks[1],
        hold.len(),
        if hold.len() == 1 { "" } else { "s" }
    ))
}
