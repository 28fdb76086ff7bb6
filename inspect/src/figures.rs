//! The figures of a recording, as PNG: the drying curve, cracks against
//! saturation by kind and period, and x–z slices through the middle of
//! the body showing cracks (and throat saturation when the recording has
//! throat data) at chosen network saturations, like the paper's Figs. 7–13.

use std::path::{Path, PathBuf};

use protocol::{CrackKind, DryingPeriod};

use crate::plot::slice::{ColorBar, Item, Shape, Slice, slice_chart};
use crate::plot::{
    Axis, Chart, RGBAColor, RGBColor, Scale, Series, SeriesStyle, blend, draw_chart, staircase,
    with_alpha,
};
use crate::recording::Recording;
use crate::timeline::{self, FrameInfo};
use crate::{InspectError, Result};

/// Colour of a normal (tensile) crack.
pub const NORMAL_CRACK: RGBColor = RGBColor(215, 25, 28);
/// Colour of a shear crack.
pub const SHEAR_CRACK: RGBColor = RGBColor(20, 20, 20);
/// Colour of a full throat; an empty one is [`GAS`], in between blended.
pub const LIQUID: RGBColor = RGBColor(33, 102, 200);
pub const GAS: RGBColor = RGBColor(225, 225, 225);
const PARTICLE: RGBColor = RGBColor(150, 150, 150);
const RATE: RGBColor = RGBColor(33, 102, 172);

/// What [`write_figures`] wrote and what it could not draw (and why).
#[derive(Debug, Clone, Default)]
pub struct FigureReport {
    pub written: Vec<PathBuf>,
    pub skipped: Vec<String>,
}

/// Writes every figure the recording has data for into `dir` (created if
/// missing); `at` are the network saturations of the slices.
pub fn write_figures(rec: &Recording, dir: &Path, at: &[f64]) -> Result<FigureReport> {
    std::fs::create_dir_all(dir).map_err(|e| InspectError::output(dir, e))?;
    let frames = timeline::frames(rec);
    let mut report = FigureReport::default();
    let mut note = |r: Result<Option<PathBuf>>, what: &str| -> Result<()> {
        match r? {
            Some(p) => report.written.push(p),
            None => report.skipped.push(what.to_string()),
        }
        Ok(())
    };
    note(
        drying_rate(rec, &frames, &dir.join("drying_rate.png")),
        "drying_rate.png: no frames with a drying rate (/pnm/stats or /pnm/forces)",
    )?;
    note(
        saturation_vs_time(&frames, &dir.join("saturation_vs_time.png")),
        "saturation_vs_time.png: no frames",
    )?;
    note(
        cracks_vs_saturation(rec, &frames, &dir.join("cracks_vs_saturation.png")),
        "cracks_vs_saturation.png: no mechanics records (/dem/bond_breaks, /dem/equilibrium)",
    )?;
    for &target in at {
        let name = format!("slice_S{target:.2}.png");
        match timeline::frame_at_saturation(&frames, target) {
            Some(f) => report
                .written
                .push(slice(rec, f, target, &dir.join(&name))?),
            None => {
                let lowest = frames.iter().map(|f| f.saturation).fold(f64::NAN, f64::min);
                report.skipped.push(format!(
                    "{name}: the network saturation never reaches {target} (lowest: {lowest})"
                ));
            }
        }
    }
    Ok(report)
}

/// Saturation at which the second drying period begins, if it does.
pub fn second_period_start(rec: &Recording, frames: &[FrameInfo]) -> Option<f64> {
    frames
        .iter()
        .find(|f| f.period == Some(DryingPeriod::Second))
        .map(|f| f.saturation)
        .or_else(|| {
            rec.breaks
                .iter()
                .find(|b| b.period == DryingPeriod::Second)
                .map(|b| b.saturation)
        })
}

fn period_mark(rec: &Recording, frames: &[FrameInfo]) -> Vec<(f64, String)> {
    second_period_start(rec, frames)
        .map(|s| vec![(s, "second period".to_string())])
        .unwrap_or_default()
}

/// Normalised drying rate against network saturation (1 → 0).
pub fn drying_rate(rec: &Recording, frames: &[FrameInfo], path: &Path) -> Result<Option<PathBuf>> {
    let pts: Vec<(f64, f64)> = if rec.stats.is_empty() {
        frames
            .iter()
            .filter_map(|f| Some((f.saturation, f.normalised_rate?)))
            .collect()
    } else {
        rec.stats
            .iter()
            .map(|s| (s.saturation, s.normalised_rate))
            .collect()
    };
    if pts.is_empty() {
        return Ok(None);
    }
    let mut chart = Chart::new(
        "Drying curve",
        Axis::new("network saturation [-]")
            .scale(Scale::Reversed)
            .range(1.0, 0.0),
        Axis::new("evaporation rate / rate of the saturated network [-]"),
    );
    chart.x_marks = period_mark(rec, frames);
    draw_chart(path, &chart, &[Series::line("", pts, RATE)])?;
    Ok(Some(path.to_path_buf()))
}

/// Network saturation against drying time.
pub fn saturation_vs_time(frames: &[FrameInfo], path: &Path) -> Result<Option<PathBuf>> {
    if frames.is_empty() {
        return Ok(None);
    }
    let pts = frames.iter().map(|f| (f.time_s, f.saturation)).collect();
    let chart = Chart::new(
        "Network saturation",
        Axis::new("drying time [s]"),
        Axis::new("network saturation [-]").range(0.0, 1.0),
    );
    draw_chart(path, &chart, &[Series::line("", pts, RATE)])?;
    Ok(Some(path.to_path_buf()))
}

/// Cumulative cracks of each kind against network saturation; solid in the
/// first drying period, dashed in the second.
pub fn cracks_vs_saturation(
    rec: &Recording,
    frames: &[FrameInfo],
    path: &Path,
) -> Result<Option<PathBuf>> {
    let has_dem = !rec.breaks.is_empty()
        || !rec.equilibrium.is_empty()
        || !rec.crack_counts.is_empty()
        || rec.summary.is_some();
    if !has_dem {
        return Ok(None);
    }
    let start = frames.first().map_or(1.0, |f| f.saturation);
    let end = frames.last().map_or(0.0, |f| f.saturation);
    let boundary = second_period_start(rec, frames);
    let mut series = Vec::new();
    for (kind, name, color) in [
        (CrackKind::Normal, "normal", NORMAL_CRACK),
        (CrackKind::Shear, "shear", SHEAR_CRACK),
    ] {
        // (saturation, cumulative count, period) after each break.
        let mut first = vec![(start, 0.0)];
        let mut second: Vec<(f64, f64)> = Vec::new();
        let mut n = 0.0;
        for b in rec.breaks.iter().filter(|b| b.kind == kind) {
            n += 1.0;
            match b.period {
                DryingPeriod::First => first.push((b.saturation, n)),
                DryingPeriod::Second => second.push((b.saturation, n)),
            }
        }
        // The first period's curve runs to the period boundary, the
        // second's from there to the last frame.
        let held = first.last().map_or(0.0, |p| p.1);
        match boundary {
            Some(s) => {
                first.push((s, held));
                second.insert(0, (s, held));
                let last = second.last().map_or(held, |p| p.1);
                second.push((end, last));
            }
            None => first.push((end, n)),
        }
        series.push(Series::new(
            format!("{name} cracks, first period"),
            first,
            color,
            SeriesStyle::Step,
        ));
        if second.len() > 1 {
            series.push(Series::new(
                format!("{name} cracks, second period"),
                staircase(&second),
                color,
                SeriesStyle::Dashed,
            ));
        }
    }
    let (first, second) = rec.breaks.iter().fold((0, 0), |(f, s), b| match b.period {
        DryingPeriod::First => (f + 1, s),
        DryingPeriod::Second => (f, s + 1),
    });
    let mut chart = Chart::new(
        format!(
            "Cracks: {} in the first drying period, {} in the second",
            first, second
        ),
        Axis::new("network saturation [-]")
            .scale(Scale::Reversed)
            .range(1.0, 0.0),
        Axis::new("broken bonds (cumulative)"),
    );
    chart.x_marks = period_mark(rec, frames);
    chart.legend = crate::plot::SeriesLabelPosition::UpperLeft;
    draw_chart(path, &chart, &series)?;
    Ok(Some(path.to_path_buf()))
}

/// Colour of a throat of saturation `s`.
pub fn throat_color(s: f64) -> RGBAColor {
    with_alpha(blend(GAS, LIQUID, s), 1.0)
}

/// The x–z slice through the middle y of the body at frame `f`: cracks up
/// to that frame and, with throat data, throat saturations.
///
/// The slice is the slab `y_mid − R ≤ y < y_mid + R` (one lattice spacing
/// thick, `y_mid` = middle of the particle centres), so it holds exactly
/// one plane of particles and one plane of pore cells.
pub fn slice(rec: &Recording, f: &FrameInfo, target: f64, path: &Path) -> Result<PathBuf> {
    let l = &rec.lattice;
    let (a, r) = (l.spacing_m(), l.radius_m);
    let um = 1e6;
    let y_mid = l.extent_m()[1] / 2.0;
    let tol = 1e-9 * a;
    let in_slab = |y: f64| y >= y_mid - r - tol && y < y_mid + r - tol;
    let [ex, _, ez] = l.extent_m();
    let mut items = Vec::new();

    for p in 0..l.particle_count {
        let [x, y, z] = l.position_m(p);
        if in_slab(y) {
            items.push(Item {
                shape: Shape::Disc {
                    centre: (x * um, z * um),
                    radius: r * um,
                    filled: false,
                },
                color: with_alpha(PARTICLE, 1.0),
            });
        }
    }
    let throat_state = rec
        .throat_geometry
        .as_ref()
        .and_then(|g| timeline::latest_at(&rec.throats, f.seq, |t| t.seq).map(|s| (g, s)));
    if let Some((g, s)) = throat_state {
        let half = rec.header.pore_length_m.max(a * 0.5) * 0.4;
        for t in 0..g.len() {
            let [x, y, z] = g.centre_m[t];
            if !in_slab(y) {
                continue;
            }
            let color = throat_color(f64::from(s.saturation[t]));
            let shape = match g.axis[t] {
                0 => Shape::Segment {
                    from: ((x - half) * um, z * um),
                    to: ((x + half) * um, z * um),
                    width_px: 6,
                },
                2 => Shape::Segment {
                    from: (x * um, (z - half) * um),
                    to: (x * um, (z + half) * um),
                    width_px: 6,
                },
                _ => Shape::Disc {
                    centre: (x * um, z * um),
                    radius: 0.2 * r * um,
                    filled: true,
                },
            };
            items.push(Item { shape, color });
        }
    }
    let breaks = timeline::breaks_up_to(&rec.breaks, f.seq);
    let mut shown = 0;
    for b in breaks {
        let [x, y, z] = b.position_m;
        if !in_slab(y) {
            continue;
        }
        shown += 1;
        let color = with_alpha(
            match b.kind {
                CrackKind::Normal => NORMAL_CRACK,
                CrackKind::Shear => SHEAR_CRACK,
            },
            1.0,
        );
        let h = 0.8 * r;
        // A crack is a disc across its bond: seen edge-on for x- and z-bonds.
        let shape = match l.axis_of_bond(b.bond as usize) {
            Some(0) => Shape::Segment {
                from: (x * um, (z - h) * um),
                to: (x * um, (z + h) * um),
                width_px: 4,
            },
            Some(2) => Shape::Segment {
                from: ((x - h) * um, z * um),
                to: ((x + h) * um, z * um),
                width_px: 4,
            },
            _ => Shape::Disc {
                centre: (x * um, z * um),
                radius: 0.45 * r * um,
                filled: true,
            },
        };
        items.push(Item { shape, color });
    }

    let mut s = Slice::new(
        format!(
            "x–z slice: S = {:.3} (first frame at or below {target}), frame {}, t = {} s",
            f.saturation,
            f.seq,
            crate::plot::tick(f.time_s)
        ),
        "x [µm]",
        "z [µm]  (top face evaporates)",
        (-r * 1.6 * um, (ex + r * 1.6) * um),
        (-r * 1.6 * um, (ez + r * 1.6) * um),
    );
    s.legend = vec![
        ("normal crack".into(), with_alpha(NORMAL_CRACK, 1.0)),
        ("shear crack".into(), with_alpha(SHEAR_CRACK, 1.0)),
        ("particle".into(), with_alpha(PARTICLE, 1.0)),
        (
            format!("cracks in slice: {shown}"),
            RGBAColor(255, 255, 255, 0.0),
        ),
        (
            format!("cracks in body: {}", breaks.len()),
            RGBAColor(255, 255, 255, 0.0),
        ),
        (
            format!("slice y = {} µm ± R", crate::plot::tick(y_mid * um)),
            RGBAColor(255, 255, 255, 0.0),
        ),
    ];
    let color = |v: f64| throat_color(v);
    if throat_state.is_some() {
        s.color_bar = Some(ColorBar {
            label: "throat saturation".into(),
            lo: 0.0,
            hi: 1.0,
            color: &color,
        });
    } else {
        s.legend
            .push(("no throat data".into(), RGBAColor(255, 255, 255, 0.0)));
    }
    slice_chart(path, &s, &items)?;
    Ok(path.to_path_buf())
}
