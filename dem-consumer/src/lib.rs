//! Bonded-particle DEM that relaxes recorded capillary-force frames and
//! records cracks. Knows the protocol, must not know the pore network.
