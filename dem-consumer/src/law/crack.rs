//! The one rule that turns a bond's stress-to-strength ratios into a crack.

use protocol::CrackKind;

/// A crack when either ratio (load / strength) reaches 1; when both do in
/// the same step, the larger ratio decides the kind (normal on a tie).
#[inline(always)]
pub fn from_ratios(normal_ratio: f64, shear_ratio: f64) -> Option<CrackKind> {
    if normal_ratio >= 1.0 || shear_ratio >= 1.0 {
        Some(if normal_ratio >= shear_ratio {
            CrackKind::Normal
        } else {
            CrackKind::Shear
        })
    } else {
        None
    }
}
