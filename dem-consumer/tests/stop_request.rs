//! The stop request is injected, not read from the process: an engine
//! asked to stop stops at its next look and reports it, one never asked
//! runs the frame to its end; both engines.

mod common;

use common::*;
use dem_consumer::relax::{DynamicRelaxation, Engine, Relaxation, STOP_POLL_STEPS, StopRequest};
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};

fn engines() -> [Engine; 2] {
    [
        Engine::Dynamic(DynamicRelaxation::new(1e-9, 100_000, 10, 0)),
        Engine::Static(Box::new(StaticRelaxation::new(StaticSettings::default()))),
    ]
}

#[test]
fn an_engine_stops_when_asked_and_only_then() {
    let dims = [3, 3, 4];
    let f = 7e-8;
    for (asked, stop) in [(true, StopRequest(|| true)), (false, StopRequest::NEVER)] {
        for mut e in engines() {
            let mut d = dem(dims, ALUMINA, &[], f);
            d.particles
                .external_force_n
                .copy_from_slice(&capillary_forces(dims, f, &|_| 1.0));
            d.external_forces_changed();
            e.set_stop_request(stop);
            let out = e.relax(&mut d, &mut |_, _, _| {});
            assert_eq!(out.interrupted, asked, "{}: {out:?}", e.name());
            if asked {
                assert!(!out.converged, "{}: {out:?}", e.name());
                assert!(out.steps <= STOP_POLL_STEPS, "{}: {out:?}", e.name());
            } else {
                assert!(out.converged, "{}: {out:?}", e.name());
            }
        }
    }
}
