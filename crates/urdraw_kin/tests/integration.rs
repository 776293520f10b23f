//! The kinematics identities, over seeded random configurations of every built-in model.
// Test helpers unwrap freely; 1.5708 rad is a taught joint value from the issue, not π/2.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]
mod batches;
mod kinematics;
