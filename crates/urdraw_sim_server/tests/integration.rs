//! The virtual controller: its servers against codec-level clients, urdraw's own `ur://`
//! backend, faults and timing.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]

mod server;
mod trajectory_following;
