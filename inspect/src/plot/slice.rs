//! A 2-D map with equal scales on both axes: line segments, discs (radius
//! in data units) and a legend and colour bar beside it. For sections
//! through a body (x–z slices of a lattice).

use std::path::Path;

use plotters::prelude::*;

use super::{FONT, RGBAColor, ensure_fonts, save_png, tick};
use crate::{InspectError, Result};

/// What to draw, in data units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A straight line `width_px` pixels wide.
    Segment {
        from: (f64, f64),
        to: (f64, f64),
        width_px: u32,
    },
    /// A circle of `radius` (data units), filled or outlined.
    Disc {
        centre: (f64, f64),
        radius: f64,
        filled: bool,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Item {
    pub shape: Shape,
    pub color: RGBAColor,
}

/// A continuous colour scale drawn beside the map.
pub struct ColorBar<'a> {
    pub label: String,
    pub lo: f64,
    pub hi: f64,
    pub color: &'a dyn Fn(f64) -> RGBAColor,
}

/// Everything about a slice chart except its items.
pub struct Slice<'a> {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Legend entries: text and colour of a filled disc.
    pub legend: Vec<(String, RGBAColor)>,
    pub color_bar: Option<ColorBar<'a>>,
    /// Largest plot area \[px\]; the image keeps the data's aspect ratio.
    pub max_plot_px: (u32, u32),
}

impl<'a> Slice<'a> {
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        x_range: (f64, f64),
        y_range: (f64, f64),
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range,
            y_range,
            legend: Vec::new(),
            color_bar: None,
            max_plot_px: (800, 1000),
        }
    }
}

const PANEL_PX: u32 = 260;
const MARGIN_PX: u32 = 15;
const Y_AREA_PX: u32 = 85;
const X_AREA_PX: u32 = 60;
const CAPTION_PX: u32 = 50;

/// Draws `items` on the map of `slice`, written as PNG.
pub fn slice_chart(path: &Path, slice: &Slice<'_>, items: &[Item]) -> Result<()> {
    ensure_fonts().map_err(|e| InspectError::plot(path, e))?;
    let err = |e: &dyn std::fmt::Display| InspectError::plot(path, e);
    let (x0, x1) = ordered(slice.x_range);
    let (y0, y1) = ordered(slice.y_range);
    let (dx, dy) = (x1 - x0, y1 - y0);
    let scale = (slice.max_plot_px.0 as f64 / dx).min(slice.max_plot_px.1 as f64 / dy);
    let plot_w = ((dx * scale).round() as u32).max(200);
    let plot_h = ((dy * scale).round() as u32).max(200);
    let width = plot_w + Y_AREA_PX + 2 * MARGIN_PX + PANEL_PX;
    let height = (plot_h + X_AREA_PX + 2 * MARGIN_PX + CAPTION_PX).max(420);

    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        // The title spans the image (it is often wider than the map).
        let body = root.titled(&slice.title, (FONT, 22)).map_err(|e| err(&e))?;
        let (left, right) = body.split_horizontally(width - PANEL_PX);
        let mut ctx = ChartBuilder::on(&left)
            .margin(MARGIN_PX)
            .x_label_area_size(X_AREA_PX)
            .y_label_area_size(Y_AREA_PX)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        let fmt = |v: &f64| tick(*v);
        ctx.configure_mesh()
            .x_desc(slice.x_label.as_str())
            .y_desc(slice.y_label.as_str())
            .x_label_formatter(&fmt)
            .y_label_formatter(&fmt)
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 19))
            .disable_mesh()
            .draw()
            .map_err(|e| err(&e))?;
        let (px_range, _) = ctx.plotting_area().get_pixel_range();
        let px_per_unit = (px_range.end - px_range.start) as f64 / dx;
        for item in items {
            let c = item.color;
            match item.shape {
                Shape::Segment { from, to, width_px } => ctx
                    .draw_series(std::iter::once(PathElement::new(
                        vec![from, to],
                        c.stroke_width(width_px),
                    )))
                    .map(|_| ()),
                Shape::Disc {
                    centre,
                    radius,
                    filled,
                } => {
                    let r = ((radius * px_per_unit).round() as i32).max(1);
                    let style = if filled {
                        c.filled()
                    } else {
                        c.stroke_width(1)
                    };
                    ctx.draw_series(std::iter::once(Circle::new(centre, r, style)))
                        .map(|_| ())
                }
            }
            .map_err(|e| err(&e))?;
        }

        let text = |s: &str, at: (i32, i32), size: u32| {
            right.draw(&Text::new(
                s.to_string(),
                at,
                (FONT, size).into_font().color(&BLACK),
            ))
        };
        let mut y = 20;
        for (label, color) in &slice.legend {
            right
                .draw(&Circle::new((20, y + 9), 7, color.filled()))
                .map_err(|e| err(&e))?;
            text(label, (36, y), 17).map_err(|e| err(&e))?;
            y += 30;
        }
        if let Some(bar) = &slice.color_bar {
            y += 20;
            text(&bar.label, (10, y), 17).map_err(|e| err(&e))?;
            y += 30;
            let (bar_h, steps) = (200, 100);
            for s in 0..steps {
                let t = 1.0 - (s as f64 + 0.5) / steps as f64;
                let v = bar.lo + (bar.hi - bar.lo) * t;
                let top = y + s * bar_h / steps;
                let bottom = y + (s + 1) * bar_h / steps;
                right
                    .draw(&Rectangle::new(
                        [(20, top), (44, bottom)],
                        (bar.color)(v).filled(),
                    ))
                    .map_err(|e| err(&e))?;
            }
            right
                .draw(&Rectangle::new(
                    [(20, y), (44, y + bar_h)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
            text(&tick(bar.hi), (52, y - 8), 16).map_err(|e| err(&e))?;
            text(&tick(bar.lo), (52, y + bar_h - 8), 16).map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    save_png(path, &pixels, (width, height))
}

fn ordered((a, b): (f64, f64)) -> (f64, f64) {
    let (lo, hi) = (a.min(b), a.max(b));
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo && (hi - lo).is_finite() {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    }
}
