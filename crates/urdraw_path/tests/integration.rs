//! Drawing pipeline, splines and edge tracing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod path;
#[cfg(feature = "image")]
mod pictures;
#[cfg(feature = "svg")]
mod svg_text;
#[cfg(feature = "image")]
mod tone;
