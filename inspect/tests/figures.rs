//! PNG figures: every figure is written, is a real PNG of sensible size,
//! and shows what it should (pixels of the series and crack colours; the
//! liquid in the slices shrinks as the network dries).

mod common;

use std::path::Path;

use common::*;
use inspect::Recording;
use inspect::figures::{LIQUID, NORMAL_CRACK, write_figures};
use inspect::plot::{Axis, Chart, RGBColor, Scale, Series, SeriesStyle, draw_chart, line_chart};

fn count_near(path: &Path, c: RGBColor, tol: i32) -> usize {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    img.pixels()
        .filter(|p| {
            (p[0] as i32 - c.0 as i32).abs() <= tol
                && (p[1] as i32 - c.1 as i32).abs() <= tol
                && (p[2] as i32 - c.2 as i32).abs() <= tol
        })
        .count()
}

#[test]
fn every_figure_is_written_and_shows_its_data() {
    let dir = temp_dir("figures");
    let rec_path = dir.join("run.mcap");
    write(&rec_path, &full_messages());
    let rec = Recording::open(&rec_path).unwrap();
    let out = dir.join("figs");
    let report = write_figures(&rec, &out, &[0.9, 0.5, 0.2]).unwrap();
    assert!(report.skipped.is_empty(), "{:?}", report.skipped);
    let names: Vec<String> = report
        .written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "drying_rate.png",
            "saturation_vs_time.png",
            "cracks_vs_saturation.png",
            "slice_S0.90.png",
            "slice_S0.50.png",
            "slice_S0.20.png"
        ]
    );
    for p in &report.written {
        let img = image::open(p).unwrap();
        assert!(img.width() >= 600 && img.height() >= 400, "{}", p.display());
    }
    // The drying curve is drawn in its colour; cracks in theirs.
    assert!(count_near(&out.join("drying_rate.png"), RGBColor(33, 102, 172), 10) > 500);
    assert!(count_near(&out.join("cracks_vs_saturation.png"), NORMAL_CRACK, 10) > 300);
    // Slices: more liquid early than late; cracks accumulate.
    let wet = count_near(&out.join("slice_S0.90.png"), LIQUID, 12);
    let dry = count_near(&out.join("slice_S0.20.png"), LIQUID, 12);
    assert!(
        wet > 2 * dry && wet > 1000,
        "liquid pixels {wet} at S=0.9, {dry} at S=0.2"
    );
    let early = count_near(&out.join("slice_S0.90.png"), NORMAL_CRACK, 10);
    let late = count_near(&out.join("slice_S0.20.png"), NORMAL_CRACK, 10);
    assert!(late > early, "crack pixels {early} early, {late} late");
}

#[test]
fn slices_that_are_never_reached_are_skipped_with_a_reason() {
    // Only the first ten frames: saturation stays above 0.68.
    let msgs: Vec<_> = full_messages()
        .into_iter()
        .filter(|m| match m {
            protocol::Message::Forces(f) => f.seq < 10,
            protocol::Message::Stats(s) => s.seq < 10,
            _ => true,
        })
        .collect();
    let rec = Recording::from_messages("short", msgs).unwrap();
    let dir = temp_dir("figures-short");
    let report = write_figures(&rec, &dir, &[0.9, 0.3]).unwrap();
    assert_eq!(report.skipped.len(), 1, "{:?}", report.skipped);
    assert!(
        report.skipped[0].contains("slice_S0.30.png"),
        "{:?}",
        report.skipped
    );
    assert!(
        report.skipped[0].contains("never reaches 0.3"),
        "{:?}",
        report.skipped
    );
    assert!(dir.join("slice_S0.90.png").exists());
}

#[test]
fn line_charts_are_reusable_with_log_and_reversed_axes() {
    let dir = temp_dir("charts");
    let pts: Vec<(f64, f64)> = (1..200)
        .map(|i| (i as f64 * 1e-3, (i as f64).powi(2)))
        .collect();
    let blue = RGBColor(0, 0, 255);
    let red = RGBColor(255, 0, 0);
    let simple = dir.join("simple.png");
    line_chart(
        &simple,
        "simple",
        "x [s]",
        "y [-]",
        &[Series::line("y", pts.clone(), blue)],
    )
    .unwrap();
    assert!(count_near(&simple, blue, 5) > 300);
    let mut chart = Chart::new(
        "log-log",
        Axis::new("time [s]").scale(Scale::Log),
        Axis::new("value").scale(Scale::Log),
    );
    chart.x_marks = vec![(0.05, "mark".into())];
    let log = dir.join("log.png");
    draw_chart(
        &log,
        &chart,
        &[
            Series::line("line", pts.clone(), blue),
            Series::new(
                "dashed",
                pts.iter().map(|&(x, y)| (x, 2.0 * y)).collect(),
                red,
                SeriesStyle::Dashed,
            ),
            Series::new(
                "markers",
                vec![(0.01, 10.0), (0.1, 1000.0)],
                red,
                SeriesStyle::Markers,
            ),
        ],
    )
    .unwrap();
    assert!(count_near(&log, blue, 5) > 300);
    let reversed = dir.join("reversed.png");
    let chart = Chart::new(
        "reversed",
        Axis::new("S").scale(Scale::Reversed),
        Axis::new("y"),
    );
    draw_chart(
        &reversed,
        &chart,
        &[Series::new(
            "",
            vec![(1.0, 0.0), (0.0, 1.0)],
            blue,
            SeriesStyle::Step,
        )],
    )
    .unwrap();
    assert!(count_near(&reversed, blue, 5) > 300);
    // A path that cannot be written is an error naming it, not a panic.
    let bad = dir.join("no-such-dir").join("x.png");
    let err = line_chart(&bad, "t", "x", "y", &[Series::line("", pts, blue)]).unwrap_err();
    assert!(err.to_string().contains("no-such-dir"), "{err}");
}
