//! End-to-end tests of the two-process pipeline; owns no physics.
