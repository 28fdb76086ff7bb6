//! PNG charts drawn with plotters on the bitmap backend, with the DejaVu
//! Sans font embedded (no system fonts needed). Reusable: nothing here
//! knows about recordings.
//!
//! - [`line_chart`]: lines with linear axes, the common case;
//! - [`draw_chart`]: the same with [`Chart`] options (log or reversed
//!   axes, fixed ranges, marked x values, size);
//! - [`slice::slice_chart`]: a 2-D map with equal scales (segments, discs,
//!   markers, legend and colour bar), for sections through a body.

pub mod slice;

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

pub use plotters::chart::SeriesLabelPosition;
pub use plotters::style::{RGBAColor, RGBColor};

use crate::{InspectError, Result};

/// Font family every chart uses (registered from the embedded DejaVu Sans).
pub const FONT: &str = "sans-serif";

/// An embedded font that plotters refused (named).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the embedded {0} font is not a valid font")]
pub struct FontError(pub &'static str);

/// Registers the embedded fonts once per process.
pub fn ensure_fonts() -> std::result::Result<(), FontError> {
    static DONE: OnceLock<std::result::Result<(), FontError>> = OnceLock::new();
    *DONE.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| FontError("DejaVu Sans"))?;
        register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            .map_err(|_| FontError("DejaVu Sans Bold"))
    })
}

/// Colours for series that have no meaning of their own (matplotlib's
/// "tab10" order, so charts look familiar).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// The `i`-th colour of [`PALETTE`], cycling.
pub fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesStyle {
    Line,
    Dashed,
    /// Filled circles, no line.
    Markers,
    /// A staircase: each value holds until the next x (cumulative counts).
    Step,
}

/// One named curve.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text; empty = not in the legend.
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub style: SeriesStyle,
}

impl Series {
    pub fn new(
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        color: RGBColor,
        style: SeriesStyle,
    ) -> Self {
        Self {
            name: name.into(),
            points,
            color,
            style,
        }
    }

    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self::new(name, points, color, SeriesStyle::Line)
    }
}

/// How values map onto an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// log10; values ≤ 0 are left out.
    Log,
    /// Linear, large values on the left / bottom (e.g. saturation 1 → 0).
    Reversed,
}

impl Scale {
    fn forward(self, v: f64) -> Option<f64> {
        let t = match self {
            Scale::Linear => v,
            Scale::Log => {
                if v <= 0.0 {
                    return None;
                }
                v.log10()
            }
            Scale::Reversed => -v,
        };
        t.is_finite().then_some(t)
    }

    /// Tick label at transformed value `t` of an axis `span` long
    /// (transformed units); round-off next to zero is shown as 0.
    fn label(self, t: f64, span: f64) -> String {
        let t = if self != Scale::Log && t.abs() < span * 1e-9 {
            0.0
        } else {
            t
        };
        match self {
            Scale::Linear => tick(t),
            Scale::Reversed => tick(-t),
            Scale::Log => {
                if (t - t.round()).abs() < 1e-9 {
                    format!("1e{}", t.round() as i64)
                } else {
                    format!("{:.1e}", 10f64.powf(t))
                }
            }
        }
    }
}

/// One axis of a [`Chart`].
#[derive(Debug, Clone, Default)]
pub struct Axis {
    pub label: String,
    pub scale: Scale,
    /// Fixed range in data units (either order); `None` = fit the data.
    pub range: Option<(f64, f64)>,
}

impl Axis {
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            ..Self::default()
        }
    }

    pub fn scale(mut self, scale: Scale) -> Self {
        self.scale = scale;
        self
    }

    pub fn range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
}

/// Everything about a line chart except its series.
#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    /// Image size \[px\].
    pub size: (u32, u32),
    /// Vertical marker lines at these x values (data units), with labels.
    pub x_marks: Vec<(f64, String)>,
    /// Where the legend goes (drawn only when a series has a name).
    pub legend: SeriesLabelPosition,
}

impl Chart {
    pub fn new(title: impl Into<String>, x: Axis, y: Axis) -> Self {
        Self {
            title: title.into(),
            x,
            y,
            size: (1000, 700),
            x_marks: Vec::new(),
            legend: SeriesLabelPosition::UpperRight,
        }
    }
}

/// A line chart with linear axes fitted to the data, written as PNG.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    draw_chart(
        path,
        &Chart::new(title, Axis::new(x_label), Axis::new(y_label)),
        series,
    )
}

/// A line chart with the options of `chart`, written as PNG.
pub fn draw_chart(path: &Path, chart: &Chart, series: &[Series]) -> Result<()> {
    ensure_fonts().map_err(|e| InspectError::plot(path, e))?;
    let (sx, sy) = (chart.x.scale, chart.y.scale);
    let transformed: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter_map(|&(x, y)| Some((sx.forward(x)?, sy.forward(y)?)))
                .collect();
            if s.style == SeriesStyle::Step {
                staircase(&pts)
            } else {
                pts
            }
        })
        .collect();
    let all = || transformed.iter().flatten();
    let xr = axis_range(&chart.x, all().map(|p| p.0));
    let yr = axis_range(&chart.y, all().map(|p| p.1));
    let err = |e: &dyn std::fmt::Display| InspectError::plot(path, e);

    let mut pixels = vec![0u8; chart.size.0 as usize * chart.size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, chart.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut ctx = ChartBuilder::on(&root)
            .caption(&chart.title, (FONT, 26))
            .margin(18)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| err(&e))?;
        let xfmt = move |v: &f64| sx.label(*v, xr.1 - xr.0);
        let yfmt = move |v: &f64| sy.label(*v, yr.1 - yr.0);
        ctx.configure_mesh()
            .x_desc(chart.x.label.as_str())
            .y_desc(chart.y.label.as_str())
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err(&e))?;
        for (x, label) in &chart.x_marks {
            let Some(t) = sx.forward(*x) else { continue };
            if !(xr.0..=xr.1).contains(&t) {
                continue;
            }
            let grey = RGBColor(120, 120, 120);
            ctx.draw_series(DashedLineSeries::new(
                [(t, yr.0), (t, yr.1)],
                8,
                6,
                grey.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
            let at = ctx.backend_coord(&(t, yr.1));
            root.draw(&Text::new(
                label.clone(),
                (at.0 + 6, at.1 + 6),
                (FONT, 16).into_font().color(&grey),
            ))
            .map_err(|e| err(&e))?;
        }
        let mut labelled = false;
        for (s, pts) in series.iter().zip(&transformed) {
            let color = s.color;
            let style = color.stroke_width(3);
            let anno = match s.style {
                SeriesStyle::Line | SeriesStyle::Step => ctx
                    .draw_series(LineSeries::new(pts.iter().copied(), style))
                    .map_err(|e| err(&e))?,
                SeriesStyle::Dashed => ctx
                    .draw_series(DashedLineSeries::new(pts.iter().copied(), 12, 6, style))
                    .map_err(|e| err(&e))?,
                SeriesStyle::Markers => ctx
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(|e| err(&e))?,
            };
            if !s.name.is_empty() {
                labelled = true;
                let dashed = s.style == SeriesStyle::Dashed;
                let markers = s.style == SeriesStyle::Markers;
                anno.label(s.name.as_str()).legend(move |(x, y)| {
                    let e: DynElement<'static, BitMapBackend, (i32, i32)> = if markers {
                        Circle::new((x + 12, y), 4, color.filled()).into_dyn()
                    } else if dashed {
                        PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(3)).into_dyn()
                    } else {
                        PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                            .into_dyn()
                    };
                    e
                });
            }
        }
        if labelled {
            ctx.configure_series_labels()
                .position(chart.legend.clone())
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font((FONT, 17))
                .draw()
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    save_png(path, &pixels, chart.size)
}

/// Encodes RGB pixels as PNG at `path`, renamed into place once complete
/// ([`protocol::output::write_file`]).
pub(crate) fn save_png(path: &Path, rgb: &[u8], (width, height): (u32, u32)) -> Result<()> {
    use image::ImageEncoder;
    protocol::output::write_file(path, |out| {
        image::codecs::png::PngEncoder::new(out)
            .write_image(rgb, width, height, image::ColorType::Rgb8)
            .map_err(|e| match e {
                image::ImageError::IoError(e) => e,
                other => std::io::Error::other(other),
            })
    })
    .map_err(InspectError::writing)
}

/// Range of an axis in transformed units: the fixed one, or the data's
/// with a margin; never empty.
fn axis_range(axis: &Axis, values: impl Iterator<Item = f64>) -> (f64, f64) {
    let fixed = axis.range.and_then(|(a, b)| {
        let (a, b) = (axis.scale.forward(a)?, axis.scale.forward(b)?);
        Some((a.min(b), a.max(b)))
    });
    let (lo, hi) = match fixed {
        Some(r) => r,
        None => {
            let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            if lo > hi {
                (0.0, 1.0)
            } else {
                let pad = (hi - lo) * 0.04;
                (lo - pad, hi + pad)
            }
        }
    };
    if hi > lo {
        (lo, hi)
    } else {
        let d = if lo == 0.0 { 0.5 } else { lo.abs() * 0.1 };
        (lo - d, hi + d)
    }
}

/// Points of a staircase through `pts`: each y holds until the next x.
pub fn staircase(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(pts.len() * 2);
    for (i, &(x, y)) in pts.iter().enumerate() {
        if i > 0 {
            out.push((x, pts[i - 1].1));
        }
        out.push((x, y));
    }
    out
}

/// A tick label: short, with an exponent only for very large or small values.
pub fn tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" { "0".into() } else { s.into() }
    }
}

/// `c` with opacity `alpha` ∈ [0, 1].
pub fn with_alpha(c: RGBColor, alpha: f64) -> RGBAColor {
    RGBAColor(c.0, c.1, c.2, alpha)
}

/// Linear blend of two colours, `t` ∈ [0, 1] (clamped).
pub fn blend(a: RGBColor, b: RGBColor, t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let m = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * t).round() as u8;
    RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_round_trip_their_labels() {
        let r = Scale::Reversed;
        assert_eq!(r.label(r.forward(0.25).unwrap(), 1.0), "0.25");
        assert_eq!(r.label(1.1e-16, 1.0), "0", "round-off next to zero");
        assert_eq!(Scale::Linear.label(1e-13, 1e-12), "1.0e-13");
        let l = Scale::Log;
        assert_eq!(l.label(l.forward(1e-3).unwrap(), 5.0), "1e-3");
        assert_eq!(Scale::Log.forward(0.0), None);
        assert_eq!(tick(2.5e-7), "2.5e-7");
        assert_eq!(tick(-0.0), "0");
    }

    #[test]
    fn staircase_holds_each_value_until_the_next_x() {
        assert_eq!(
            staircase(&[(0.0, 0.0), (1.0, 2.0), (3.0, 5.0)]),
            vec![(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (3.0, 2.0), (3.0, 5.0)]
        );
    }
}
