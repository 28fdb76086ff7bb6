//! What a recording holds: topics with counts and schemas, the drying-time
//! range, the header, and the drying end and run summary when present.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use protocol::{CrackKind, DryingEnd, DryingPeriod, RecordingHeader, RunSummary};
use serde::Serialize;

use crate::raw;
use crate::recording::Recording;
use crate::timeline;
use crate::{InspectError, Result};

#[derive(Debug, Clone, Serialize)]
pub struct Info {
    pub file: String,
    pub size_bytes: u64,
    /// `Some(why)` for a recording that stops short (a run killed or out of
    /// disk: no summary section, the last chunk cut); everything else here
    /// is then of the complete messages before the cut. `None` = complete.
    pub partial: Option<String>,
    pub messages: u64,
    pub topics: Vec<TopicInfo>,
    /// Frames (force frames, else stats, else equilibrium reports).
    pub frames: usize,
    /// First and last frame time [s of drying]; `None` without frames.
    pub drying_time_s: Option<[f64; 2]>,
    /// First and last frame network saturation.
    pub saturation: Option<[f64; 2]>,
    pub header: RecordingHeader,
    pub throats: Option<ThroatInfo>,
    pub cracks: CrackInfo,
    pub drying_end: Option<DryingEnd>,
    pub summary: Option<RunSummary>,
}

#[derive(Debug, Clone, Serialize)]
pub struct TopicInfo {
    pub topic: String,
    pub messages: u64,
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    /// Log time of the first and last message, as seconds (log time \[ns\] /
    /// 1e9: drying seconds for this project's topics).
    pub log_time_s: [f64; 2],
}

#[derive(Debug, Clone, Serialize)]
pub struct ThroatInfo {
    pub throats: usize,
    pub surface_throats: usize,
    pub saturation_frames: usize,
}

/// Bond breaks in /dem/bond_breaks by kind and period.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CrackInfo {
    pub normal_first_period: u64,
    pub shear_first_period: u64,
    pub normal_second_period: u64,
    pub shear_second_period: u64,
}

/// Reads `path` once for its topics and once for its content. A recording
/// that stops short (see [`Info::partial`]) is reported up to the cut,
/// not refused; damage is an error.
pub fn info(path: &Path) -> Result<Info> {
    let size_bytes = std::fs::metadata(path)
        .map_err(|e| InspectError::io(path, e))?
        .len();
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut messages = 0;
    let cut = raw::for_each_complete_message(path, |m| {
        messages += 1;
        let t = m.log_time as f64 * 1e-9;
        let e = topics
            .entry(m.channel.topic.clone())
            .or_insert_with(|| TopicInfo {
                topic: m.channel.topic.clone(),
                messages: 0,
                schema: m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                schema_encoding: m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.encoding.clone())
                    .unwrap_or_default(),
                message_encoding: m.channel.message_encoding.clone(),
                log_time_s: [t, t],
            });
        e.messages += 1;
        e.log_time_s = [e.log_time_s[0].min(t), e.log_time_s[1].max(t)];
        Ok(())
    })?;
    let (rec, decoded_cut) = Recording::open_prefix(path)?;
    // Both readers stop at the same record; the protocol one says more
    // (a temporary file of a killed run is named as such).
    let partial = decoded_cut.map(|e| e.to_string()).or(cut);
    let frames = timeline::frames(&rec);
    let mut cracks = CrackInfo::default();
    for b in &rec.breaks {
        let slot = match (b.kind, b.period) {
            (CrackKind::Normal, DryingPeriod::First) => &mut cracks.normal_first_period,
            (CrackKind::Shear, DryingPeriod::First) => &mut cracks.shear_first_period,
            (CrackKind::Normal, DryingPeriod::Second) => &mut cracks.normal_second_period,
            (CrackKind::Shear, DryingPeriod::Second) => &mut cracks.shear_second_period,
        };
        *slot += 1;
    }
    Ok(Info {
        file: path.display().to_string(),
        size_bytes,
        partial,
        messages,
        topics: topics.into_values().collect(),
        frames: frames.len(),
        drying_time_s: frames
            .first()
            .zip(frames.last())
            .map(|(a, b)| [a.time_s, b.time_s]),
        saturation: frames
            .first()
            .zip(frames.last())
            .map(|(a, b)| [a.saturation, b.saturation]),
        throats: rec.throat_geometry.as_ref().map(|g| ThroatInfo {
            throats: g.len(),
            surface_throats: g.surface.iter().filter(|&&s| s).count(),
            saturation_frames: rec.throats.len(),
        }),
        header: rec.header,
        cracks,
        drying_end: rec.drying_end,
        summary: rec.summary,
    })
}

impl Info {
    /// Pretty JSON, final newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_else(|e| {
            // Only non-string map keys could fail, and there are none.
            format!("{{\"error\": \"{e}\"}}")
        });
        s.push('\n');
        s
    }

    /// The human form.
    pub fn to_text(&self) -> String {
        let mut o = String::new();
        let h = &self.header;
        let _ = writeln!(
            o,
            "{}  ({} bytes, {} messages)",
            self.file, self.size_bytes, self.messages
        );
        if let Some(why) = &self.partial {
            let _ = writeln!(
                o,
                "PARTIAL RECORDING (incomplete: the writer did not finish it): {why}\n\
                 everything below is of the {} complete messages before the cut",
                self.messages
            );
        }
        let _ = writeln!(o, "\ntopics:");
        let w = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5);
        for t in &self.topics {
            let _ = writeln!(
                o,
                "  {:<w$}  {:>8}  {} ({}, {})  log time {} .. {} s",
                t.topic,
                t.messages,
                t.schema,
                t.schema_encoding,
                t.message_encoding,
                g(t.log_time_s[0]),
                g(t.log_time_s[1]),
            );
        }
        let _ = writeln!(o, "\nframes: {}", self.frames);
        if let (Some([t0, t1]), Some([s0, s1])) = (self.drying_time_s, self.saturation) {
            let _ = writeln!(o, "drying time: {} .. {} s", g(t0), g(t1));
            let _ = writeln!(o, "saturation:  {} .. {}", g(s0), g(s1));
        }
        let _ = writeln!(o, "\nheader:");
        let rows: [(&str, String); 16] = [
            (
                "protocol",
                format!("{}.{}", h.protocol.major, h.protocol.minor),
            ),
            ("producer", h.producer.clone()),
            ("units", h.units.clone()),
            ("lattice", format!("{:?}", h.lattice)),
            ("particle_radius_m", g(h.particle_radius_m)),
            ("pore_length_m", g(h.pore_length_m)),
            (
                "particles / bonds",
                format!("{} / {}", h.particle_count, h.bond_count),
            ),
            ("pore nodes", h.pore_node_count.to_string()),
            (
                "throats (surface)",
                format!("{} ({})", h.throat_count, h.surface_throat_count),
            ),
            ("incidence", h.incidence_convention.clone()),
            ("force_scale_n", g(h.force_scale_n)),
            ("regime", h.regime.to_string()),
            ("seed", h.seed.to_string()),
            ("keyframe_interval", h.keyframe_interval.to_string()),
            ("initial_liquid_mass_kg", g(h.initial_liquid_mass_kg)),
            (
                "scene",
                format!(
                    "{} lines of TOML (see --json)",
                    h.scene_toml.lines().count()
                ),
            ),
        ];
        for (k, v) in rows {
            let _ = writeln!(o, "  {k:<24}{v}");
        }
        if let Some(t) = &self.throats {
            let _ = writeln!(
                o,
                "\nthroat data: {} throats ({} surface), saturations in {} frames",
                t.throats, t.surface_throats, t.saturation_frames
            );
        }
        let c = &self.cracks;
        let _ = writeln!(
            o,
            "\nbond breaks: first period {} normal + {} shear, second period {} normal + {} shear",
            c.normal_first_period,
            c.shear_first_period,
            c.normal_second_period,
            c.shear_second_period
        );
        match &self.drying_end {
            Some(e) => {
                let _ = writeln!(
                    o,
                    "\ndrying end: {} after {} frames, {} events, {} s of drying; final \
                     saturation {}; evaporated {} of {} kg; {} vapour solves; wall {} s",
                    e.status,
                    e.frames,
                    e.events,
                    g(e.time_s),
                    g(e.final_saturation),
                    g(e.evaporated_mass_kg),
                    g(e.initial_liquid_mass_kg),
                    e.vapour_solves,
                    g(e.wall_time_s)
                );
                effects(&mut o, &e.effects);
            }
            None => {
                let _ = writeln!(o, "\ndrying end: none (no /pnm/end)");
            }
        }
        match &self.summary {
            Some(s) => {
                let _ = writeln!(
                    o,
                    "\nrun summary: {} — material {}; {} frames, {} DEM steps, dt {} s, mass \
                     scaling {}; cracks {} normal + {} shear of {} bonds (broken fraction {}); \
                     first period {} + {}, second period {} + {}; wall {} s",
                    s.status,
                    s.material,
                    s.frames,
                    s.dem_steps_total,
                    g(s.time_step_s),
                    g(s.mass_scaling),
                    s.cracks_normal,
                    s.cracks_shear,
                    s.bonds_total,
                    g(s.broken_fraction),
                    s.first_period.normal,
                    s.first_period.shear,
                    s.second_period.normal,
                    s.second_period.shear,
                    g(s.wall_time_s)
                );
                effects(&mut o, &s.effects);
            }
            None => {
                let _ = writeln!(o, "\nrun summary: none (no /dem/summary)");
            }
        }
        o
    }
}

fn effects(o: &mut String, effects: &[protocol::EffectCounter]) {
    for e in effects {
        let _ = writeln!(
            o,
            "    {:<22}{:<5} work {:>14}  {} s",
            e.name,
            if e.enabled { "on" } else { "off" },
            e.work,
            g(e.time_s)
        );
    }
}

/// A number in a short, exact-enough form.
fn g(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        let s = format!("{v:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.6e}")
    }
}
