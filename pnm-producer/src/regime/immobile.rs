//! Immobile liquid (no flow): every meniscus throat loses exactly the
//! vapour flux at its own interface. No clusters are needed, and none are
//! labelled.

use protocol::EffectCounter;

use super::{CLUSTER_LABELLING, FluxChange, Regime, RegimeError};
use crate::network::Network;
use crate::phase::{Emptied, Phase};

#[derive(Debug, Default)]
pub struct Immobile;

impl Regime for Immobile {
    fn name(&self) -> &'static str {
        "immobile"
    }

    fn rates(
        &mut self,
        net: &Network,
        phase: &Phase,
        _changed: FluxChange<'_>,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError> {
        // Every meniscus throat drains, so every one is visited anyway.
        out.clear();
        for &t in phase.meniscus_throats.as_slice() {
            let q = phase.throat_flux(net, t as usize);
            if q > 0.0 {
                out.push((t, q));
            }
        }
        Ok(())
    }

    fn on_emptied(&mut self, _net: &Network, _phase: &Phase, _t: usize, _changed: &Emptied) {}

    fn cluster_count(&self) -> u32 {
        0
    }

    fn effects(&self) -> Vec<EffectCounter> {
        vec![EffectCounter {
            name: CLUSTER_LABELLING.into(),
            enabled: false,
            work: 0,
            time_s: 0.0,
        }]
    }
}
