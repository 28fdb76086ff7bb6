//! `gather`: the study table from the replays' `/dem/summary` records.
//! One row per (scene, regime, material set), each quantity as mean ±
//! sample standard deviation over the seeds; written as CSV (full
//! precision: the same outputs give the same bytes, wherever they were
//! computed), Markdown (rounded, for reading) and a PNG (every seed's value
//! and the mean, per row). Refuses to write anything while a task is not
//! complete, and names those tasks.

use std::fmt::Write as _;
use std::path::PathBuf;

use inspect::plot::{Axis, Chart, Series, SeriesStyle, draw_chart, palette};
use protocol::RunSummary;

use crate::completion;
use crate::error::{Result, StudyError};
use crate::plan::Plan;
use crate::study_file::{Quantity, Regime};
use crate::task::Status;

/// One replay's numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub seed: u64,
    pub summary: RunSummary,
}

/// One row of the study table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub scene: String,
    pub regime: Regime,
    pub set: String,
    /// In the study's seed order.
    pub samples: Vec<Sample>,
}

impl Row {
    /// Mean and sample standard deviation (0 for one seed) of `q`.
    pub fn mean_std(&self, q: Quantity) -> (f64, f64) {
        let v: Vec<f64> = self
            .samples
            .iter()
            .map(|s| q.of(&s.summary) as f64)
            .collect();
        mean_std(&v)
    }
}

/// The study table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub quantities: Vec<Quantity>,
    pub rows: Vec<Row>,
}

/// Files `gather` wrote.
#[derive(Debug, Clone)]
pub struct Written {
    pub csv: PathBuf,
    pub markdown: PathBuf,
    pub png: PathBuf,
}

/// Mean and sample standard deviation (n − 1; 0 for one value).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// Reads every task's replays; refuses when one is not complete.
pub fn collect(plan: &Plan) -> Result<Table> {
    let missing: Vec<String> = plan
        .tasks
        .iter()
        .filter(|t| !Status::of(t).is_complete())
        .map(|t| t.id.clone())
        .collect();
    if !missing.is_empty() {
        return Err(StudyError::Incomplete {
            missing,
            total: plan.tasks.len(),
        });
    }
    let mut rows: Vec<Row> = Vec::new();
    for t in &plan.tasks {
        for r in &t.replays {
            let (_, summary) = completion::replay(&r.path);
            let summary = summary.ok_or_else(|| StudyError::Output {
                path: r.path.clone(),
                reason: "was complete a moment ago, now it is not (is a run writing it?)".into(),
            })?;
            let sample = Sample {
                seed: t.seed,
                summary,
            };
            match rows
                .iter_mut()
                .find(|row| row.scene == t.scene_name && row.regime == t.regime && row.set == r.set)
            {
                Some(row) => row.samples.push(sample),
                None => rows.push(Row {
                    scene: t.scene_name.clone(),
                    regime: t.regime,
                    set: r.set.clone(),
                    samples: vec![sample],
                }),
            }
        }
    }
    Ok(Table {
        quantities: plan.study.quantities.clone(),
        rows,
    })
}

impl Table {
    /// `scene,regime,material,seeds,<q>_mean,<q>_std,…`, values in Rust's
    /// shortest round-trip spelling.
    pub fn csv(&self) -> String {
        let mut s = String::from("scene,regime,material,seeds");
        for q in &self.quantities {
            let _ = write!(s, ",{0}_mean,{0}_std", q.key());
        }
        s.push('\n');
        for r in &self.rows {
            let _ = write!(
                s,
                "{},{},{},{}",
                csv_field(&r.scene),
                r.regime.as_str(),
                csv_field(&r.set),
                r.samples.len()
            );
            for q in &self.quantities {
                let (m, sd) = r.mean_std(*q);
                let _ = write!(s, ",{m},{sd}");
            }
            s.push('\n');
        }
        s
    }

    /// A Markdown table, mean ± std rounded to 0.1 crack.
    pub fn markdown(&self, title: &str) -> String {
        let mut s = format!(
            "# {title}\n\nCracks at the end of drying, mean ± sample std over the seeds.\n\n"
        );
        s.push_str("| row | scene | regime | material set | seeds |");
        for q in &self.quantities {
            let _ = write!(s, " {} |", q.label());
        }
        s.push_str("\n|---:|---|---|---|---:|");
        for _ in &self.quantities {
            s.push_str("---:|");
        }
        s.push('\n');
        for (i, r) in self.rows.iter().enumerate() {
            let _ = write!(
                s,
                "| {} | {} | {} | {} | {} |",
                i + 1,
                r.scene,
                r.regime.as_str(),
                r.set,
                r.samples.len()
            );
            for q in &self.quantities {
                let (m, sd) = r.mean_std(*q);
                let _ = write!(s, " {m:.1} ± {sd:.1} |");
            }
            s.push('\n');
        }
        s
    }

    /// A chart: x = the row number of the Markdown table, y = cracks; one
    /// marker per seed and quantity (no lines: the rows are categories).
    pub fn draw(&self, path: &std::path::Path, title: &str) -> Result<()> {
        let series: Vec<Series> = self
            .quantities
            .iter()
            .enumerate()
            .map(|(qi, q)| {
                // Quantities side by side within a row, so they do not hide each other.
                let dx = 0.5 * (qi as f64 + 0.5) / self.quantities.len() as f64 - 0.25;
                let points = self
                    .rows
                    .iter()
                    .enumerate()
                    .flat_map(|(ri, r)| {
                        r.samples
                            .iter()
                            .map(move |s| ((ri + 1) as f64 + dx, q.of(&s.summary) as f64))
                    })
                    .collect();
                Series::new(q.label(), points, palette(qi), SeriesStyle::Markers)
            })
            .collect();
        let mut chart = Chart::new(
            title,
            Axis::new("row of the table (table.md)"),
            Axis::new("cracks at the end of drying, every seed"),
        );
        chart.x = chart.x.range(0.5, self.rows.len() as f64 + 0.5);
        chart.x_marks = (1..=self.rows.len())
            .map(|i| (i as f64, i.to_string()))
            .collect();
        draw_chart(path, &chart, &series).map_err(|e| StudyError::Plot {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }
}

/// Gathers the study and writes `table.csv`, `table.md` and `table.png`
/// into its output directory.
pub fn write(plan: &Plan) -> Result<(Table, Written)> {
    let table = collect(plan)?;
    let out = &plan.study.out_dir;
    let title = format!("Study {}", plan.study.name);
    let written = Written {
        csv: out.join("table.csv"),
        markdown: out.join("table.md"),
        png: out.join("table.png"),
    };
    crate::write_file(&written.csv, table.csv().as_bytes())?;
    crate::write_file(&written.markdown, table.markdown(&title).as_bytes())?;
    table.draw(&written.png, &title)?;
    Ok((table, written))
}

/// A CSV field, quoted when it holds a separator or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
