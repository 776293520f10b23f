//! One module per subcommand group.
pub mod draw;
pub mod kin;
pub mod sources;
pub mod svg_out;
