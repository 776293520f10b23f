//! The `urdraw` command line: argument parsing (`args`, validated once into `config`),
//! one module per command (`commands`), output formatting (`output`) and exit codes: 0 done,
//! 1 a task that cannot be done (a failed preflight, a run that stopped), 2 bad input.

/// `println!` that returns the write's error (as [`error::Stdout`]) instead of panicking on a
/// closed pipe or a full disk.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err($crate::error::Stdout)
    }};
}

/// `print!` (flushed) that returns the write's error, as [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut stdout = std::io::stdout().lock();
        write!(stdout, $($arg)*)
            .and_then(|()| stdout.flush())
            .map_err($crate::error::Stdout)
    }};
}

/// `eprintln!` that never panics: a message that cannot be written to stderr (closed, or a
/// full disk) is dropped, as there is nowhere left to say so; the exit status still tells.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod args;
mod commands;
mod config;
mod error;
mod files;
mod jobs;
mod lines;
mod output;
#[cfg(feature = "ros2")]
mod ros2;
mod signals;
mod taught;

use std::io::Write as _;
use std::process::ExitCode;

use clap::Parser;

use crate::args::{Cli, Command};

/// Runs a command; `Ok(false)` is a run that finished but failed (exit status 1).
fn run(cli: Cli) -> anyhow::Result<bool> {
    match cli.command {
        Command::Fk(args) => commands::kin::fk(args).map(|()| true),
        Command::Ik(args) => commands::kin::ik(args).map(|()| true),
        Command::Jacobian(args) => commands::kin::jacobian(args).map(|()| true),
        Command::Draw(args) => commands::draw::draw(args),
        Command::Paths(args) => commands::paths::paths(args).map(|()| true),
        Command::Report(args) => commands::report::report(args).map(|()| true),
        Command::SimServer(args) => commands::sim_server::sim_server(args).map(|()| true),
        Command::Teach(args) => commands::teach::teach(args).map(|()| true),
        Command::Calibrate(args) => commands::calibrate::calibrate(args).map(|()| true),
    }
}

/// Clap's usage errors, folded onto one line (help and version pass through as they are).
fn parse_args() -> Result<Cli, ExitCode> {
    match Cli::try_parse() {
        Ok(cli) => Ok(cli),
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            Err(ExitCode::SUCCESS)
        }
        Err(e) => {
            let text = e.render().to_string();
            let message: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
                .map(|l| l.strip_prefix("error: ").unwrap_or(l))
                .collect();
            // "… were not provided:" introduces the next line rather than ending a clause.
            let mut line = String::new();
            for part in message {
                if !line.is_empty() {
                    line.push_str(if line.ends_with(':') { " " } else { "; " });
                }
                line.push_str(part);
            }
            errln!("urdraw: error: {line}");
            Err(ExitCode::from(2))
        }
    }
}

fn main() -> ExitCode {
    let cli = match parse_args() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            // One line: the error and its causes, joined, skipping a cause the message above
            // it already quotes (many errors name their source in their own text).
            let mut message = e.to_string();
            for cause in e.chain().skip(1) {
                let cause = cause.to_string();
                if !message.contains(&cause) {
                    message.push_str(": ");
                    message.push_str(&cause);
                }
            }
            // A reader that went away (`urdraw … | head`) ends urdraw quietly with 141 (128 +
            // SIGPIPE), as SIGPIPE ends C tools. SIGPIPE itself stays ignored, so that a robot
            // connection that drops is an error the backend handles, never a silent death.
            if e.downcast_ref::<error::Stdout>()
                .is_some_and(|s| s.0.kind() == std::io::ErrorKind::BrokenPipe)
            {
                return ExitCode::from(141);
            }
            let message = message.replace('\n', " ");
            // stderr may be gone too: nothing is left to tell then.
            let _ = writeln!(std::io::stderr(), "urdraw: error: {message}");
            if let Some(error::Interrupted(signal)) = e.downcast_ref::<error::Interrupted>() {
                ExitCode::from(signals::exit_status(signal))
            } else if e.downcast_ref::<error::TaskFailure>().is_some() {
                ExitCode::from(1)
            } else {
                ExitCode::from(2)
            }
        }
    }
}
