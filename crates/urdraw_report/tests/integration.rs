//! Golden files for the report's SVG panels, and the report's determinism.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod report;
