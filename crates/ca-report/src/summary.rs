//! `summary.md`: the numbers of the session and one line per picture.

use std::fmt::Write as _;

use super::data::SessionData;
use super::series::argmin;
use super::setup::Setup;

/// The markdown text.
pub fn markdown(file: &str, data: &SessionData, setup: &Setup, pictures: &[String]) -> String {
    let mut s = String::new();
    let metres = |p: Option<(f64, f64)>| {
        p.map_or("— (none)".to_string(), |(t, v)| {
            format!("{v:.3} m (at {t:.2} s)")
        })
    };
    let tool = |f: fn(&SessionData) -> Option<f64>| {
        f(data).map_or("— (no /ca/control_state)".to_string(), |v| {
            format!("{:.1} mm", 1e3 * v)
        })
    };
    let faults = if data.faults_raised.is_empty() {
        "none".to_string()
    } else {
        data.faults_raised
            .iter()
            .map(|(kind, n)| format!("{kind} × {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(s, "# Session report: `{file}`\n");
    let _ = writeln!(s, "| quantity | value |\n|---|---|");
    let rows = [
        ("duration", format!("{:.2} s", data.end_s)),
        ("depth frames", data.frames.to_string()),
        ("control cycles (recorded)", data.cycles.to_string()),
        ("surveillance distance ρ", format!("{:.2} m", setup.rho_m)),
        (
            "min perceived control-point distance",
            metres(argmin(&data.perceived)),
        ),
        (
            "ground-truth min robot–obstacle distance",
            metres(argmin(&data.truth)),
        ),
        (
            "collisions (ground truth)",
            format!(
                "{} ({} cycles in contact)",
                data.collision_events,
                data.collision_times.len()
            ),
        ),
        ("faults raised", faults),
        ("max tool displacement", tool(max_displacement)),
        ("final tool displacement", tool(final_displacement)),
    ];
    for (k, v) in rows {
        let _ = writeln!(s, "| {k} | {v} |");
    }
    let _ = writeln!(s, "\n## Pictures\n");
    for p in pictures {
        let _ = writeln!(s, "- {p}");
    }
    let notes: Vec<&String> = data.warnings.iter().chain(&setup.notes).collect();
    if !notes.is_empty() {
        let _ = writeln!(s, "\n## Notes\n");
        for n in notes {
            let _ = writeln!(s, "- {n}");
        }
    }
    s
}

fn max_displacement(data: &SessionData) -> Option<f64> {
    data.control
        .iter()
        .map(|c| c.tool_displacement_m)
        .filter(|v| v.is_finite())
        .reduce(f64::max)
}

fn final_displacement(data: &SessionData) -> Option<f64> {
    data.control.last().map(|c| c.tool_displacement_m)
}
