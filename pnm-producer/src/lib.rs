//! Pore network drying: the network, vapour transport, liquid regimes and
//! capillary forces. Knows the protocol, must not know the DEM.
