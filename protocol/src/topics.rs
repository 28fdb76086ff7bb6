//! The topic registry: every topic once, with its [`crate::Message`]
//! variant, body type, name, codec and schema file. The topic-name
//! constants below, the `Message` enum with its topic and codec, the
//! decoders and the schema table are all generated from this one list, so
//! adding a topic is one entry here (plus its body type in `messages` and
//! a schema file: see [`crate::schema`]), and no match can forget one.
//!
//! Bulk topics (one value per particle, bond or throat) use bincode,
//! everything else JSON.

/// Calls `$m!` with the registry, one `Variant(BodyType) CONST = "name",
/// Codec, "schema-file.json";` entry per topic, after `$extra` (one token
/// tree, e.g. a parenthesised argument list) when given.
macro_rules! for_each_topic {
    ($m:ident $(, $extra:tt)?) => {
        $m! {
            $($extra)?
            Header(RecordingHeader) HEADER = "/pnm/header", Json, "pnm-header.json";
            Forces(ForceFrame) FORCES = "/pnm/forces", Bincode, "pnm-forces.json";
            Stats(DryingStats) STATS = "/pnm/stats", Json, "pnm-stats.json";
            DryingEnd(DryingEnd) DRYING_END = "/pnm/end", Json, "pnm-end.json";
            BondBreak(BondBreak) BOND_BREAKS = "/dem/bond_breaks", Json, "dem-bond_breaks.json";
            Equilibrium(EquilibriumReport) EQUILIBRIUM = "/dem/equilibrium", Json,
                "dem-equilibrium.json";
            ContactForces(ContactForceSnapshot) CONTACT_FORCES = "/dem/contact_forces", Bincode,
                "dem-contact_forces.json";
            CrackCounts(FrameCrackCounts) CRACK_COUNTS = "/dem/crack_counts", Json,
                "dem-crack_counts.json";
            Summary(RunSummary) SUMMARY = "/dem/summary", Json, "dem-summary.json";
            ThroatGeometry(ThroatGeometry) THROAT_GEOMETRY = "/pnm/throat_geometry", Bincode,
                "pnm-throat_geometry.json";
            Throats(ThroatSaturations) THROATS = "/pnm/throats", Bincode, "pnm-throats.json";
        }
    };
}
pub(crate) use for_each_topic;

macro_rules! topic_names {
    ($($variant:ident($ty:ty) $konst:ident = $name:literal, $codec:ident, $file:literal;)*) => {
        $(
            #[doc = concat!("`", $name, "`")]
            pub const $konst: &str = $name;
        )*
        /// Every topic name, in registry order.
        pub const ALL: &[&str] = &[$($konst),*];
    };
}
for_each_topic!(topic_names);
