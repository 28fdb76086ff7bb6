//! Interaction laws: what two neighbouring particles do to each other.
//!
//! Every pair has the linear contact with Coulomb friction ([`contact`]);
//! a *bond law* adds the cement between them: none ([`unbonded`]), the
//! contact bond ([`contact_bond`]) or the parallel bond
//! ([`parallel_bond`]). A bond law is one file implementing [`BondLaw`],
//! which owns everything the engines need to know about it:
//!
//! * its material keys under `[bond]` and their validation
//!   ([`BondLaw::KEYS`], [`BondLaw::from_keys`]);
//! * its force and moment update in the explicit kernel
//!   ([`BondLaw::slot`]), and optionally a four-lane version
//!   ([`BondLaw::LANES`], `BondLaw::group`);
//! * its springs, which the time-step bound, the damping table and the
//!   static engine's linearised stiffness use ([`BondLaw::springs`]);
//! * its load in the static engine's small-displacement statics
//!   ([`BondLaw::static_load`]) and its crack check ([`BondLaw::ratios`],
//!   [`BondLaw::crack`]);
//! * the name of its effect counter ([`BondLaw::EFFECT`]).
//!
//! The explicit kernel and the static engine are generic over the law:
//! each is instantiated once per law, so the hot loops hold no dispatch.
//!
//! **Adding a law** is a new file here implementing [`BondLaw`], its
//! `mod` line and one line in `for_each_bond_law!` (see the crate README for an example).

pub mod contact;
pub mod contact_bond;
pub mod crack;
pub mod parallel_bond;
pub mod unbonded;

use protocol::CrackKind;

use crate::damping::ViscousTable;
use crate::vec3::V3;
use parallel_bond::BondLoad;

/// Every bond law, listed once: `variant => type`. The [`Bond`] enum, the
/// `bond.model` values, the effect counters and the engines' dispatch are
/// generated from this list.
macro_rules! for_each_bond_law {
    ($then:ident) => {
        $then! {
            None => crate::law::unbonded::Unbonded,
            Contact => crate::law::contact_bond::ContactBond,
            Parallel => crate::law::parallel_bond::ParallelBond,
        }
    };
}

/// The kinematics of one pair from the old state, as every law sees it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairMotion {
    /// Unit normal from the lower to the upper particle.
    pub n: V3,
    /// Overlap `2R − |d|` \[m\] (negative when apart).
    pub overlap: f64,
    /// Tangential relative velocity of the contact points [m/s].
    pub vs: V3,
    /// Relative spin `ω_j − ω_i` (zero without rotation) [rad/s].
    pub dw: V3,
}

/// The contact spring's part of a slot, which a bond law may change.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactPart {
    /// Normal force \[N\] (compression positive) and shear force \[N\].
    pub f_n: f64,
    pub f_s: V3,
    /// The spring acts (touching, or held by the bond).
    pub active: bool,
    pub touching: bool,
    /// Coulomb-cap evaluations.
    pub friction: u64,
}

/// A slot's bond state.
pub(crate) struct BondSlot<'a> {
    pub intact: &'a mut bool,
    pub shear_n: &'a mut V3,
    pub moment_nm: &'a mut V3,
    pub locked_normal_n: &'a f64,
    pub locked_shear_n: &'a V3,
    pub locked_moment_nm: &'a V3,
}

/// What a bond adds to its slot in one step.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BondPart {
    /// Elastic normal force \[N\] (compression positive) and shear force \[N\].
    pub normal_n: f64,
    pub shear_n: V3,
    /// Moment on the upper particle, dashpots included [N m].
    pub moment_nm: V3,
    /// The bond's springs act (selects the viscous coefficient).
    pub holds: bool,
    /// The bond broke: kind, normal and shear stress \[Pa\].
    pub crack: Option<(CrackKind, f64, f64)>,
}

/// The springs of an intact bond, beside the contact's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Springs {
    /// Normal and shear force per unit relative displacement \[N/m\].
    pub normal_n_m: f64,
    pub shear_n_m: f64,
    /// Bending and twisting moment per unit relative rotation [N m/rad].
    pub bending_nm: f64,
    pub twisting_nm: f64,
}

/// A pair's load as the static engine ranks and checks it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairLoad {
    /// Contact normal force \[N\] (compression positive) and shear force.
    pub contact_normal_n: f64,
    pub contact_shear_n: V3,
    /// The bond's load that counts toward its strength.
    pub bond: BondLoad,
    /// Bond normal.
    pub n: V3,
}

/// What a law's parameters are resolved against.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LawInputs {
    pub particle_radius_m: f64,
    /// The recording's capillary force scale `f` \[N\].
    pub force_scale_n: f64,
}

/// A bond law. See the module docs for what it owns.
pub(crate) trait BondLaw:
    Copy + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
    /// Its `bond.model` value.
    const MODEL: &'static str;
    /// Its effect counter in the run summary (`None`: no work to count).
    const EFFECT: Option<&'static str>;
    /// Its keys under `[bond]` (besides `model` and `created`).
    const KEYS: &'static [&'static str];
    /// Slots carry an intact bond at the start.
    const BONDS: bool;
    /// It carries moments: rotation is integrated unless the material
    /// says otherwise.
    const MOMENTS: bool;
    /// While intact it holds the contact spring closed in tension and
    /// without slip.
    const GRIPS_CONTACT: bool;
    /// While intact it adds [`Self::springs`] beside the contact's.
    const ADDS_SPRINGS: bool;
    /// It has a four-lane kernel path (`group`).
    const LANES: bool = false;

    /// Constants of one kernel step, derived once from the law.
    type Step: Copy + Send + Sync;

    /// The law read from its keys, validated (the error names the key).
    fn from_keys(keys: &BondKeys<'_>, at: &LawInputs) -> Result<Self, KeyError>;
    /// The law inside `bond`, if it is this one.
    fn of(bond: &Bond) -> Option<&Self>;
    /// The same law with infinite strengths.
    fn unbreakable(&self) -> Self;
    /// The springs of an intact bond (zero if it adds none).
    fn springs(&self) -> Springs {
        Springs::default()
    }
    fn step_constants(&self, dt_s: f64, viscous: &ViscousTable) -> Self::Step;

    /// The bond's part of a slot in the explicit kernel, from the old
    /// state (`contact` already holds the contact spring's forces, with
    /// `active` set when [`Self::GRIPS_CONTACT`] holds it). Breaks the bond
    /// when it reaches its strength.
    #[allow(clippy::too_many_arguments)]
    fn slot<const ROT: bool, const VISC: bool>(
        step: &Self::Step,
        law: &contact::ContactLaw,
        viscous: &ViscousTable,
        m: &PairMotion,
        contact: &mut ContactPart,
        st: BondSlot<'_>,
        locked: bool,
    ) -> BondPart;

    /// Slots `at..at + 4` of a run, four lanes at a time (see
    /// `crate::kernel::simd`), bit-identical to [`Self::slot`] on each;
    /// returns false, having stored nothing, to have the scalar code do
    /// the group (a law does so when one of the four bonds breaks).
    #[cfg(target_arch = "x86_64")]
    fn group<const ROT: bool, const VISC: bool>(
        _s: pulp::x86::V3,
        _h: &crate::kernel::Hot<Self>,
        _r: &mut crate::kernel::Run<'_>,
        _acc: &mut crate::kernel::Acc<'_>,
        _at: usize,
    ) -> bool {
        false
    }

    /// The bond's load in the static engine's linear statics, in total
    /// form, for overlap `overlap`, tangential contact-point displacement
    /// `ds` and relative rotation `phi` (`None` without rotation) of a pair
    /// along axis `d`. Adds its elastic energy \[J\] to `energy`, term by
    /// term.
    fn static_load(
        &self,
        _d: usize,
        _overlap: f64,
        _ds: V3,
        _phi: Option<V3>,
        _energy: &mut f64,
    ) -> BondLoad {
        BondLoad::default()
    }
    /// Load-to-strength ratios `(normal, shear)` of an intact bond; `None`
    /// if nothing can break.
    fn ratios(&self, load: &PairLoad) -> Option<(f64, f64)>;
    /// The crack the load causes, if any: kind, normal and shear stress
    /// \[Pa\], by the kernel's own check.
    fn crack(&self, load: &PairLoad) -> Option<(CrackKind, f64, f64)>;
    /// Elastic energy \[J\] of the bond's own springs.
    fn energy_j(&self, _overlap: f64, _shear: V3, _moment: V3, _n: V3) -> f64 {
        0.0
    }
}

/// Something to do with the material's bond law, instantiated per law.
pub(crate) trait WithLaw {
    type Out;
    fn run<B: BondLaw>(self, law: &B) -> Self::Out;
}

macro_rules! define_bond {
    ($($variant:ident => $law:path,)*) => {
        /// A material's bond law with its parameters (SI).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum Bond {
            $($variant($law),)*
        }

        impl Bond {
            /// Runs `f` with the law's type.
            pub(crate) fn with<W: WithLaw>(&self, f: W) -> W::Out {
                match self {
                    $(Bond::$variant(b) => f.run(b),)*
                }
            }

            /// The law named `model` read from its keys.
            pub(crate) fn from_keys(
                model: &str,
                keys: &BondKeys<'_>,
                at: &LawInputs,
            ) -> Result<Self, KeyError> {
                $(if model == <$law as BondLaw>::MODEL {
                    keys.only(<$law as BondLaw>::KEYS, model)?;
                    return <$law as BondLaw>::from_keys(keys, at).map(Bond::$variant);
                })*
                Err(KeyError::UnknownModel {
                    model: model.into(),
                    known: MODELS.join(", "),
                })
            }
        }

        /// The `bond.model` values.
        pub const MODELS: &[&str] = &[$(<$law as BondLaw>::MODEL,)*];
        /// Every key some law reads under `[bond]`.
        pub const ALL_KEYS: &[&[&str]] = &[$(<$law as BondLaw>::KEYS,)*];
        /// The effect counters of the laws that have one, in list order.
        pub const EFFECTS: &[Option<&str>] = &[$(<$law as BondLaw>::EFFECT,)*];
    };
}
for_each_bond_law!(define_bond);

/// The law's constants, read through the enum.
struct Traits {
    effect: Option<&'static str>,
    bonds: bool,
    moments: bool,
    grips_contact: bool,
}

struct ReadTraits;

impl WithLaw for ReadTraits {
    type Out = Traits;
    fn run<B: BondLaw>(self, _: &B) -> Traits {
        Traits {
            effect: B::EFFECT,
            bonds: B::BONDS,
            moments: B::MOMENTS,
            grips_contact: B::GRIPS_CONTACT,
        }
    }
}

struct SpringsOf;
impl WithLaw for SpringsOf {
    type Out = Option<Springs>;
    fn run<B: BondLaw>(self, law: &B) -> Self::Out {
        B::ADDS_SPRINGS.then(|| law.springs())
    }
}

impl Bond {
    fn traits(&self) -> Traits {
        self.with(ReadTraits)
    }
    /// Its effect counter's name.
    pub fn effect(&self) -> Option<&'static str> {
        self.traits().effect
    }
    /// Slots start with an intact bond.
    pub fn bonds(&self) -> bool {
        self.traits().bonds
    }
    /// It carries moments (rotation is integrated by default).
    pub fn carries_moments(&self) -> bool {
        self.traits().moments
    }
    /// While intact it holds the contact spring in tension, without slip.
    pub fn grips_contact(&self) -> bool {
        self.traits().grips_contact
    }
    /// The springs an intact bond adds, if it adds any.
    pub fn springs(&self) -> Option<Springs> {
        self.with(SpringsOf)
    }
    /// The parallel bond, if this is one.
    pub fn parallel(&self) -> Option<&parallel_bond::ParallelBond> {
        parallel_bond::ParallelBond::of(self)
    }
    /// The same law with infinite strengths: nothing can break it.
    pub fn unbreakable(&self) -> Bond {
        macro_rules! each {
            ($($variant:ident => $law:path,)*) => {
                match self {
                    $(Bond::$variant(b) => Bond::$variant(b.unbreakable()),)*
                }
            };
        }
        for_each_bond_law!(each)
    }
}

/// Why a material key was refused: a bond law's own keys, and the range
/// checks every material key shares (the caller adds the material file).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeyError {
    #[error("bond.{key} must be a number, got {got}")]
    NotANumber { key: String, got: String },
    #[error("bond.{key} is not used by bond model {model}")]
    Unused { key: String, model: String },
    #[error("unknown key bond.{key}; the bond keys are model, created, {known}")]
    Unknown { key: String, known: String },
    #[error("bond.model = {model:?} is not a bond law; one of {known}")]
    UnknownModel { model: String, known: String },
    #[error("{first} and {second} are exclusive")]
    Exclusive { first: String, second: String },
    #[error("give bond.{both} or both bond.{normal} and bond.{shear}")]
    GiveOne {
        both: String,
        normal: String,
        shear: String,
    },
    #[error("bond.{key} is required for {law}")]
    Required { key: String, law: String },
    #[error("{key} = {value} must be {allowed}")]
    OutOfRange {
        key: String,
        value: f64,
        allowed: &'static str,
    },
}

/// The keys under a material's `[bond]` table, read by a law.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BondKeys<'a> {
    pub table: &'a toml::Table,
}

impl BondKeys<'_> {
    /// The number under `key`, if given.
    pub fn number(&self, key: &str) -> Result<Option<f64>, KeyError> {
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::Float(x)) => Ok(Some(*x)),
            Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
            Some(other) => Err(KeyError::NotANumber {
                key: key.into(),
                got: other.to_string(),
            }),
        }
    }

    /// Refuses a key the law `model` does not read.
    fn only(&self, keys: &[&str], model: &str) -> Result<(), KeyError> {
        for k in self.table.keys() {
            if k != "model" && k != "created" && !keys.contains(&k.as_str()) {
                return Err(KeyError::Unused {
                    key: k.clone(),
                    model: model.into(),
                });
            }
        }
        Ok(())
    }

    /// One of a "both" key and a pair of specific keys.
    pub fn pair(&self, both: &str, normal: &str, shear: &str) -> Result<(f64, f64), KeyError> {
        match (
            self.number(both)?,
            self.number(normal)?,
            self.number(shear)?,
        ) {
            (Some(b), None, None) => Ok((b, b)),
            (None, Some(n), Some(s)) => Ok((n, s)),
            (Some(_), _, _) => Err(KeyError::Exclusive {
                first: format!("bond.{both}"),
                second: format!("bond.{normal}/{shear}"),
            }),
            _ => Err(KeyError::GiveOne {
                both: both.into(),
                normal: normal.into(),
                shear: shear.into(),
            }),
        }
    }
}

/// Refuses a key under `[bond]` that no law reads (at parse time, so an
/// override with a typo is named at once).
pub(crate) fn known_bond_key(key: &str) -> Result<(), KeyError> {
    if key == "model" || key == "created" || ALL_KEYS.iter().any(|ks| ks.contains(&key)) {
        Ok(())
    } else {
        let mut all: Vec<&str> = ALL_KEYS.iter().flat_map(|k| k.iter().copied()).collect();
        all.sort_unstable();
        all.dedup();
        Err(KeyError::Unknown {
            key: key.into(),
            known: all.join(", "),
        })
    }
}

/// `v` if it is finite and > 0.
pub(crate) fn positive(key: &str, v: f64) -> Result<f64, KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(KeyError::OutOfRange {
            key: key.into(),
            value: v,
            allowed: "a positive finite number",
        })
    }
}

/// `v` if it is finite and ≥ 0.
pub(crate) fn non_negative(key: &str, v: f64) -> Result<f64, KeyError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(KeyError::OutOfRange {
            key: key.into(),
            value: v,
            allowed: "a finite number ≥ 0",
        })
    }
}
