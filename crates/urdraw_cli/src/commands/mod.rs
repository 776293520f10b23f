//! One module per subcommand group.
pub mod draw;
pub mod kin;
pub mod report;
pub mod sim_server;
pub mod sources;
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
