//! The run record against run directories written before it existed (`fixtures/`): they
//! load, and writing what was loaded gives the same bytes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod record;
