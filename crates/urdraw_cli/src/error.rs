//! The errors the CLI tells apart by their type.

/// A task that cannot be done (an unreachable or unsafe taught pose, a failed preflight, a
/// controller that refuses), as opposed to malformed input: the CLI exits with status 1 for
/// it, 2 for the rest.
#[derive(Debug)]
pub struct TaskFailure(pub String);

impl std::fmt::Display for TaskFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TaskFailure {}

/// Standard output could not be written (a closed pipe: exit 141, quietly; a full disk: an
/// error, exit 2), in place of `println!`'s panic.
#[derive(Debug)]
pub struct Stdout(pub std::io::Error);

impl std::fmt::Display for Stdout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot write to stdout: {}", self.0)
    }
}

impl std::error::Error for Stdout {}

/// The command was interrupted by SIGINT or SIGTERM before it finished (what it holds), and
/// cleaned up after itself: exit status 128 + the signal's number, as a shell reports a
/// process the signal ended.
#[derive(Debug)]
pub struct Interrupted(pub &'static str);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted by {}", self.0)
    }
}

impl std::error::Error for Interrupted {}
