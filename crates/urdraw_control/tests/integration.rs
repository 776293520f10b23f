//! Safety checks, controller steps, the T formulas, the runs, and the workspace's layers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]

mod calibrate;
mod control;
mod layers;
mod trajectory;
