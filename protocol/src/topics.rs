//! Topic names, in one place.

pub const HEADER: &str = "/pnm/header";
pub const FORCES: &str = "/pnm/forces";
pub const STATS: &str = "/pnm/stats";
pub const THROAT_GEOMETRY: &str = "/pnm/throat_geometry";
pub const THROATS: &str = "/pnm/throats";
pub const DRYING_END: &str = "/pnm/end";
pub const BOND_BREAKS: &str = "/dem/bond_breaks";
pub const EQUILIBRIUM: &str = "/dem/equilibrium";
pub const CONTACT_FORCES: &str = "/dem/contact_forces";
pub const CRACK_COUNTS: &str = "/dem/crack_counts";
pub const SUMMARY: &str = "/dem/summary";
