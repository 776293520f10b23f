//! RTDE and dashboard: codecs, the server, third-party clients.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::approx_constant)]

mod ur;
