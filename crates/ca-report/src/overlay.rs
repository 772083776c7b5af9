//! Drawing primitives of `closest.png`: arrows clipped to the image, the colour bar and the
//! legend.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::image::{ramp, Labels, ARROW, ROBOT_TINT, SUPPORT_TINT, TITLE_H};
use super::plots::{pe, FONT};

/// The drawing area of the picture (pixel coordinates).
pub type Canvas<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// Pixel rectangle ((x0, y0), (x1, y1)), inclusive.
pub type PixelRect = ((i32, i32), (i32, i32));

/// A clipped segment: (start, end, whether the original end point is inside).
pub type ClippedSegment = ((i32, i32), (i32, i32), bool);

/// The part of segment a→b inside `rect` (Liang–Barsky); whether b itself is inside.
pub fn clip(a: (i32, i32), b: (i32, i32), rect: PixelRect) -> Option<ClippedSegment> {
    let ((x0, y0), (x1, y1)) = rect;
    let inside = |p: (i32, i32)| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1;
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, f64::from(a.0 - x0)),
        (dx, f64::from(x1 - a.0)),
        (-dy, f64::from(a.1 - y0)),
        (dy, f64::from(y1 - a.1)),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            t0 = t0.max(q / p);
        } else {
            t1 = t1.min(q / p);
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + (t * dx).round() as i32, a.1 + (t * dy).round() as i32);
    Some((at(t0), at(t1), inside(b)))
}

pub fn shaft(root: &Canvas<'_>, a: (i32, i32), b: (i32, i32)) -> Result<()> {
    for (color, width) in [(BLACK, 6), (ARROW, 3)] {
        root.draw(&PathElement::new(vec![a, b], color.stroke_width(width)))
            .map_err(pe)?;
    }
    Ok(())
}

pub fn arrow(root: &Canvas<'_>, a: (i32, i32), b: (i32, i32)) -> Result<()> {
    let (dx, dy) = (f64::from(b.0 - a.0), f64::from(b.1 - a.1));
    let len = dx.hypot(dy);
    if len < 2.0 {
        return Ok(());
    }
    let (ux, uy) = (dx / len, dy / len);
    let head = 14.0_f64.min(0.5 * len);
    let wing = |s: f64| {
        (
            b.0 - (head * ux - s * 0.5 * head * uy).round() as i32,
            b.1 - (head * uy + s * 0.5 * head * ux).round() as i32,
        )
    };
    for (color, width) in [(BLACK, 6), (ARROW, 3)] {
        root.draw(&PathElement::new(vec![a, b], color.stroke_width(width)))
            .map_err(pe)?;
        root.draw(&PathElement::new(
            vec![wing(1.0), b, wing(-1.0)],
            color.stroke_width(width),
        ))
        .map_err(pe)?;
    }
    Ok(())
}

/// Colour bar and legend right of the image.
pub fn side_panel(
    root: &Canvas<'_>,
    img_w: i32,
    (near, far): (f64, f64),
    labels: &Labels,
) -> Result<()> {
    let x0 = img_w + 30;
    let (top, bar_h) = (TITLE_H + 40, 300);
    let font = (FONT, 19).into_font().color(&BLACK);
    root.draw_text("depth [m]", &font, (x0, top - 30))
        .map_err(pe)?;
    for k in 0..bar_h {
        let c = ramp(f64::from(k) / f64::from(bar_h - 1));
        root.draw(&PathElement::new(
            vec![(x0, top + k), (x0 + 30, top + k)],
            c,
        ))
        .map_err(pe)?;
    }
    for k in 0..=4 {
        let y = top + k * (bar_h - 1) / 4;
        let d = near + (far - near) * f64::from(k) / 4.0;
        root.draw(&PathElement::new(vec![(x0 + 30, y), (x0 + 38, y)], BLACK))
            .map_err(pe)?;
        root.draw_text(&format!("{d:.2}"), &font, (x0 + 44, y - 9))
            .map_err(pe)?;
    }
    root.draw_text("black = no depth", &font, (x0, top + bar_h + 12))
        .map_err(pe)?;
    let mut y = top + bar_h + 60;
    let entry_font = (FONT, 18).into_font().color(&BLACK);
    for (n, color, text) in [
        (labels.robot, ROBOT_TINT, "robot (self-filter mask)"),
        (labels.support, SUPPORT_TINT, "table/floor (support filter)"),
    ] {
        if n > 0 {
            root.draw(&Rectangle::new(
                [(x0, y - 8), (x0 + 28, y + 8)],
                color.mix(0.7).filled(),
            ))
            .map_err(pe)?;
            root.draw_text(text, &entry_font, (x0 + 40, y - 9))
                .map_err(pe)?;
            y += 36;
        }
    }
    root.draw(&Rectangle::new(
        [(x0, y - 10), (x0 + 28, y + 10)],
        RGBColor(60, 60, 60).filled(),
    ))
    .map_err(pe)?;
    root.draw(&Circle::new((x0 + 14, y), 8, WHITE.stroke_width(2)))
        .map_err(pe)?;
    root.draw_text("control sphere", &entry_font, (x0 + 40, y - 9))
        .map_err(pe)?;
    y += 36;
    root.draw(&Circle::new((x0 + 14, y), 8, ARROW.stroke_width(4)))
        .map_err(pe)?;
    root.draw_text("closest sphere", &entry_font, (x0 + 40, y - 9))
        .map_err(pe)?;
    y += 36;
    arrow(root, (x0, y), (x0 + 28, y))?;
    root.draw_text("repulsive velocity", &entry_font, (x0 + 40, y - 9))
        .map_err(pe)?;
    y += 36;
    root.draw(&Cross::new((x0 + 14, y), 7, BLACK.stroke_width(5)))
        .map_err(pe)?;
    root.draw(&Cross::new((x0 + 14, y), 7, WHITE.stroke_width(2)))
        .map_err(pe)?;
    root.draw_text("closest obstacle point", &entry_font, (x0 + 40, y - 9))
        .map_err(pe)?;
    Ok(())
}
