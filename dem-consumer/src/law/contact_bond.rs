//! Contact bond (PFC; paper Table 4): the linear contact law continued into
//! tension. It breaks as a *normal crack* when the tensile force `−F_n`
//! reaches `F_n,max`, or as a *shear crack* when `|F_s|` reaches `F_s,max`;
//! afterwards the pair is an ordinary frictional contact (its shear force
//! is set to the friction limit `μ max(F_n, 0)`).
//!
//! Stresses reported at break are force / `πR²` (the particle's
//! cross-section), since a contact bond has no area of its own.

use protocol::CrackKind;

use super::contact::{ContactLaw, coulomb_cap};
use super::{
    Bond, BondKeys, BondLaw, BondPart, BondSlot, ContactPart, KeyError, LawInputs, PairLoad,
    PairMotion, positive,
};
use crate::damping::ViscousTable;
use crate::vec3::norm;

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactBond {
    pub normal_strength_n: f64,
    pub shear_strength_n: f64,
    pub area_m2: f64,
}

impl ContactBond {
    /// The crack for tensile force `tension` (positive = tension) and shear
    /// force magnitude `shear`, if any; the larger ratio wins a tie-in-step.
    #[inline(always)]
    pub fn crack(&self, tension: f64, shear: f64) -> Option<CrackKind> {
        // Fast reject without division (the hot path).
        if tension < self.normal_strength_n && shear < self.shear_strength_n {
            return None;
        }
        let (normal, shear) = self.ratios(tension, shear);
        super::crack::from_ratios(normal, shear)
    }

    /// Load-to-strength ratios `(−F_n/F_n,max, |F_s|/F_s,max)`.
    #[inline(always)]
    pub fn ratios(&self, tension: f64, shear: f64) -> (f64, f64) {
        (
            tension / self.normal_strength_n,
            shear / self.shear_strength_n,
        )
    }
}

impl BondLaw for ContactBond {
    const MODEL: &'static str = "contact";
    const EFFECT: Option<&'static str> = Some("contact_bonds");
    const KEYS: &'static [&'static str] = &[
        "normal_strength_n",
        "shear_strength_n",
        "strength_n",
        "strength_over_force_scale",
    ];
    const BONDS: bool = true;
    const MOMENTS: bool = false;
    const GRIPS_CONTACT: bool = true;
    const ADDS_SPRINGS: bool = false;
    const LANES: bool = true;
    type Step = ContactBond;

    fn from_keys(keys: &BondKeys<'_>, at: &LawInputs) -> Result<Self, KeyError> {
        let over = keys.number("strength_over_force_scale")?;
        let both = keys.number("strength_n")?;
        let specific = keys.number("normal_strength_n")?.is_some()
            || keys.number("shear_strength_n")?.is_some();
        let (n, s) = match (over, both) {
            (Some(_), Some(_)) => {
                return Err(KeyError::Exclusive {
                    first: "bond.strength_over_force_scale".into(),
                    second: "bond.strength_n".into(),
                });
            }
            (Some(x), None) if !specific => {
                let x = positive("bond.strength_over_force_scale", x)?;
                let f = positive("recording force_scale_n", at.force_scale_n)?;
                (x * f, x * f)
            }
            (Some(_), None) => {
                return Err(KeyError::Exclusive {
                    first: "bond.strength_over_force_scale".into(),
                    second: "bond.normal_strength_n/shear_strength_n".into(),
                });
            }
            _ => keys.pair("strength_n", "normal_strength_n", "shear_strength_n")?,
        };
        let r = at.particle_radius_m;
        Ok(Self {
            normal_strength_n: positive("bond normal strength", n)?,
            shear_strength_n: positive("bond shear strength", s)?,
            area_m2: std::f64::consts::PI * r * r,
        })
    }

    fn of(bond: &Bond) -> Option<&Self> {
        match bond {
            Bond::Contact(b) => Some(b),
            _ => None,
        }
    }

    fn unbreakable(&self) -> Self {
        Self {
            normal_strength_n: f64::INFINITY,
            shear_strength_n: f64::INFINITY,
            ..*self
        }
    }

    fn step_constants(&self, _: f64, _: &ViscousTable) -> Self {
        *self
    }

    /// An intact bond grips the contact spring; when it breaks, the pair
    /// becomes a frictional contact at once (capped if touching, open if
    /// not).
    #[inline(always)]
    fn slot<const ROT: bool, const VISC: bool>(
        cb: &Self,
        law: &ContactLaw,
        _: &ViscousTable,
        _: &PairMotion,
        c: &mut ContactPart,
        st: BondSlot<'_>,
        _: bool,
    ) -> BondPart {
        let mut part = BondPart::default();
        if *st.intact {
            let shear = norm(c.f_s);
            if let Some(kind) = cb.crack(-c.f_n, shear) {
                *st.intact = false;
                part.crack = Some((kind, -c.f_n / cb.area_m2, shear / cb.area_m2));
                if c.touching {
                    c.friction += 1;
                    c.f_s = coulomb_cap(c.f_s, law.friction * c.f_n);
                } else {
                    c.f_n = 0.0;
                    c.f_s = [0.0; 3];
                    c.active = false;
                }
            }
        }
        part
    }

    /// An intact bond grips the spring; a group in which one may break
    /// (the fast reject of [`ContactBond::crack`] fails) is left to
    /// [`Self::slot`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn group<const ROT: bool, const VISC: bool>(
        s: pulp::x86::V3,
        h: &crate::kernel::Hot<Self>,
        r: &mut crate::kernel::Run<'_>,
        acc: &mut crate::kernel::Acc<'_>,
        at: usize,
    ) -> bool {
        use crate::kernel::simd::{dot3, intact, mask_bits, neg, spring_group};
        let bonded = intact(r, at);
        let (normal, shear) = (h.bond.normal_strength_n, h.bond.shear_strength_n);
        spring_group::<Self, ROT, VISC>(s, h, r, acc, at, Some(bonded), |c| {
            let holds = s.and_m64x4(
                s.cmp_lt_f64x4(neg(s, c.f_n), s.splat_f64x4(normal)),
                s.cmp_lt_f64x4(s.sqrt_f64x4(dot3(s, c.f_s, c.f_s)), s.splat_f64x4(shear)),
            );
            mask_bits(s, s.and_m64x4(bonded, s.not_m64x4(holds))) != 0
        })
    }

    fn ratios(&self, l: &PairLoad) -> Option<(f64, f64)> {
        Some(ContactBond::ratios(
            self,
            -l.contact_normal_n,
            norm(l.contact_shear_n),
        ))
    }

    fn crack(&self, l: &PairLoad) -> Option<(CrackKind, f64, f64)> {
        let shear = norm(l.contact_shear_n);
        ContactBond::crack(self, -l.contact_normal_n, shear)
            .map(|k| (k, -l.contact_normal_n / self.area_m2, shear / self.area_m2))
    }
}
