//! Safety checks, controller steps, the T formulas and the driver loop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]

mod control;
mod trajectory;
