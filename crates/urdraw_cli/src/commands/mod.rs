//! One module per command; they share the argument declarations (`args`), the validated
//! configuration (`config`), the jobs (`jobs`) and the output (`output`), never each other —
//! except [`teach::read_taught`], the reader of the file `teach` writes.
pub mod draw;
pub mod kin;
pub mod paths;
pub mod report;
pub mod sim_server;
pub mod teach;

/// A task that cannot be done (an unreachable or unsafe taught pose, a failed preflight), as
/// opposed to malformed input: the CLI exits with status 1 for it, 2 for the rest.
#[derive(Debug)]
pub struct TaskFailure(pub String);

impl std::fmt::Display for TaskFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TaskFailure {}
