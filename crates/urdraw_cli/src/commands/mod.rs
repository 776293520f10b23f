//! One module per subcommand group.
pub mod draw;
pub mod kin;
