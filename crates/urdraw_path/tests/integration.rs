//! Drawing pipeline, splines and edge tracing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod path;
