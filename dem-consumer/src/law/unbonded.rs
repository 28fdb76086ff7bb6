//! No cement (`bond.model = "none"`): the pairs are frictional contacts
//! only, which bear compression and nothing breaks.

use protocol::CrackKind;

use super::{
    Bond, BondKeys, BondLaw, BondPart, BondSlot, ContactPart, KeyError, LawInputs, PairLoad,
    PairMotion,
};
use crate::damping::ViscousTable;
use crate::law::contact::ContactLaw;

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Unbonded;

impl BondLaw for Unbonded {
    const MODEL: &'static str = "none";
    const EFFECT: Option<&'static str> = None;
    const KEYS: &'static [&'static str] = &[];
    const BONDS: bool = false;
    const MOMENTS: bool = false;
    const GRIPS_CONTACT: bool = false;
    const ADDS_SPRINGS: bool = false;
    const LANES: bool = true;
    type Step = ();

    fn from_keys(_: &BondKeys<'_>, _: &LawInputs) -> Result<Self, KeyError> {
        Ok(Self)
    }

    fn of(bond: &Bond) -> Option<&Self> {
        match bond {
            Bond::None(b) => Some(b),
            _ => None,
        }
    }

    fn unbreakable(&self) -> Self {
        *self
    }

    fn step_constants(&self, _: f64, _: &ViscousTable) {}

    #[inline(always)]
    fn slot<const ROT: bool, const VISC: bool>(
        _: &(),
        _: &ContactLaw,
        _: &ViscousTable,
        _: &PairMotion,
        _: &mut ContactPart,
        _: BondSlot<'_>,
        _: bool,
    ) -> BondPart {
        BondPart::default()
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn group<const ROT: bool, const VISC: bool>(
        s: pulp::x86::V3,
        h: &crate::kernel::Hot<Self>,
        r: &mut crate::kernel::Run<'_>,
        acc: &mut crate::kernel::Acc<'_>,
        at: usize,
    ) -> bool {
        crate::kernel::simd::spring_group::<Self, ROT, VISC>(s, h, r, acc, at, None, |_| false)
    }

    fn ratios(&self, _: &PairLoad) -> Option<(f64, f64)> {
        None
    }

    fn crack(&self, _: &PairLoad) -> Option<(CrackKind, f64, f64)> {
        None
    }
}
