//! End-to-end runs of the `urdraw` binary.
// Test helpers unwrap freely; 1.5708 rad is a taught joint value from the issue, not π/2.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]
mod draw;
mod drawings;
mod issue_011;
mod issue_012;
mod kin;
mod report;
mod sim_server;
