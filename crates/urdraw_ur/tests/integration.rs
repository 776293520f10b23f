//! The codecs: round trips, UR's exact bytes and types, and decoders that survive random and
//! mutated input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod codecs;
mod script;
