//! End-to-end runs of the `urdraw` binary.
// Test helpers unwrap freely; 1.5708 rad is a taught joint value of the original project, not π/2.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]
mod board_calibration;
mod bounded_inputs;
mod draw;
mod drawings;
mod kin;
mod live;
mod motion_limits;
mod preflight_and_report;
mod report;
mod resume;
#[cfg(feature = "ros2")]
mod ros2_action;
#[cfg(feature = "ros2")]
mod ros2_topics;
mod sim_server;
mod support;
mod surface_contact;

use std::sync::{PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};

/// The machine the tests share. A test against a sim-server streams commands at the control
/// rate in real time and measures what the controller recorded (its rates, accelerations,
/// late commands): it runs [`alone`], while every other test holds a [`shared`] lock, so a
/// CPU-heavy neighbour (a release-build drawing, Chromium, TOPP-RA) cannot starve its stream
/// on a 2-core machine. A writer waiting blocks new readers, so it is not starved itself.
static MACHINE: RwLock<()> = RwLock::new(());

/// The whole machine, for a real-time test (one that runs a sim-server).
pub fn alone() -> RwLockWriteGuard<'static, ()> {
    MACHINE.write().unwrap_or_else(PoisonError::into_inner)
}

/// A share of the machine, for every other test.
pub fn shared() -> RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(PoisonError::into_inner)
}
