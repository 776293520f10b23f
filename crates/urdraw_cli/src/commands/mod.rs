//! One module per command. They share the argument declarations (`args`), the validated
//! configuration (`config`), the jobs (`jobs`), the taught-points file (`taught`) and the
//! output (`output`), never each other.
pub mod calibrate;
pub mod draw;
pub mod kin;
pub mod paths;
pub mod report;
pub mod sim_server;
pub mod teach;
