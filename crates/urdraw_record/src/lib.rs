//! The run record: what `urdraw draw … --out DIR` writes, as types.
//!
//! # Overview
//!
//! A run directory holds `summary.json` ([`Summary`]) and, per method, `METHOD/run.jsonl`
//! (one [`RunEvent`] per line) and `METHOD/drawing.svg`. The CLI writes the summary through
//! [`write_summary`] and the events through [`RunLog`], an
//! [`urdraw_control::EventSink`]; the report, `--resume` and the tests read them
//! through [`load`] and [`read_events`], and [`resume`] continues an interrupted run from
//! them. The file names are spelt here only ([`summary_path`], [`events_path`],
//! [`drawing_path`], [`report_path`]). So the files have one owner: a misspelt key is a
//! compile error here, and a file that does not match (a missing section, a joint vector of
//! five numbers, an unknown key) is a [`RecordError`] naming the file and line, not a report
//! with a panel missing.
//!
//! The formats on disk are exactly those written before these types existed (keys in
//! alphabetical order, serde_json's round-trip floats), so old run directories load and
//! report identically; `tests/fixtures` holds two, with the reports rendered from them then.
//!
//! # Example
//!
//! ```
//! use urdraw_control::{controller::{Method, StepContext}, safety, task_t};
//! use urdraw_kin::{DhModel, fk, model::tool0_from_pen};
//! use urdraw_record::{RunLog, RunEvent};
//! use urdraw_robot::sim::{SimConfig, SimRobot};
//!
//! let model = DhModel::ur5();
//! let pen = tool0_from_pen();
//! let q0 = task_t::default_start_joints();
//! let start = fk::base_from_tcp(&model, &pen, &q0);
//! let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
//! let plan = task_t::plan_t(&start, &end, 0.02)?;
//! let safety = safety::Safety::new(safety::SafetyConfig::default_for(&model));
//! let ctx = StepContext { model: &model, tool0_from_tcp: &pen, safety: &safety };
//! let mut robot = SimRobot::new(model.clone(), pen, q0, SimConfig::default())?;
//! let mut log = RunLog::in_memory();
//! urdraw_control::run(&mut robot, &ctx, &plan, &urdraw_control::DriveOptions::new(Method::Ik), &mut log);
//! let events = log.finish()?;
//! let reached = events.iter().filter(|e| matches!(e, RunEvent::Waypoint { .. })).count();
//! assert_eq!(reached, 6);
//! // One line of run.jsonl, as it is written:
//! let line = serde_json::to_string(&events[0])?;
//! assert!(line.starts_with(r#"{"event":"state","q":[2.7498,"#));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - [`load`] reads every event but the commands into memory (about 64 bytes per state);
//!   [`for_each_event`] streams them instead (the report reads a run directory that way).

pub mod board_file;
mod event;
mod fingerprint;
pub mod resume;
mod summary;

use std::io::BufRead;
use std::path::{Path, PathBuf};

pub use event::{FLUSH_BYTES, RunEvent, RunLog};
pub use fingerprint::Fingerprint;
pub use summary::{
    DrawingStats, LimitsRecord, ModelRecord, PenRecord, PlanWaypoint, Preflight, RunRecord,
    RunStatusName, SafetyRecord, Setup, SplineRecord, Summary, WaypointRecord, joints,
};

/// A record that cannot be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file is not what a run writes.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Format {
        /// The file.
        path: PathBuf,
        /// The line (1-based), where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A value that parses but is not usable (a D-H table with a NaN, a matrix that is not a
    /// rigid transform).
    #[error("summary.json: {field}: {message}")]
    Invalid {
        /// Which field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

impl RecordError {
    fn read(path: &Path, source: std::io::Error) -> Self {
        RecordError::Read {
            path: path.to_path_buf(),
            source,
        }
    }

    fn write(path: &Path, source: std::io::Error) -> Self {
        RecordError::Write {
            path: path.to_path_buf(),
            source,
        }
    }

    fn invalid(field: &'static str, e: impl std::fmt::Display) -> Self {
        RecordError::Invalid {
            field,
            message: e.to_string(),
        }
    }
}

/// One method's events.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodLog {
    /// `ik`, `rr` or `jt`.
    pub method: String,
    /// Its `run.jsonl`, in order.
    pub events: Vec<RunEvent>,
}

/// A whole run directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// `summary.json`.
    pub summary: Summary,
    /// Every run's events, in the summary's run order.
    pub methods: Vec<MethodLog>,
}

/// `DIR/summary.json`.
pub fn summary_path(dir: &Path) -> PathBuf {
    dir.join("summary.json")
}

/// `DIR/METHOD/run.jsonl`.
pub fn events_path(dir: &Path, method: &str) -> PathBuf {
    dir.join(method).join("run.jsonl")
}

/// `DIR/METHOD/drawing.svg`: the ink of one method's run.
pub fn drawing_path(dir: &Path, method: &str) -> PathBuf {
    dir.join(method).join("drawing.svg")
}

/// `DIR/report.html`: where `urdraw report DIR` and `draw --report` write by default.
pub fn report_path(dir: &Path) -> PathBuf {
    dir.join("report.html")
}

/// Reads `DIR/summary.json`.
pub fn read_summary(dir: &Path) -> Result<Summary, RecordError> {
    let path = summary_path(dir);
    let text = std::fs::read_to_string(&path).map_err(|e| RecordError::read(&path, e))?;
    // serde's message names the line and column itself.
    serde_json::from_str(&text).map_err(|e| RecordError::Format {
        path,
        line: None,
        message: e.to_string(),
    })
}

/// Writes `DIR/summary.json` (pretty-printed, a newline at the end).
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<(), RecordError> {
    let path = summary_path(dir);
    // Through a temporary file and a rename: a run killed while writing leaves the old
    // summary whole, never half of a new one.
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, format!("{}\n", to_pretty_json(summary)))
        .map_err(|e| RecordError::write(&partial, e))?;
    std::fs::rename(&partial, &path).map_err(|e| RecordError::write(&path, e))
}

/// The summary as `summary.json` holds it (and `--json` prints it), without the final
/// newline.
pub fn to_pretty_json(summary: &Summary) -> String {
    // A struct of plain fields always serializes.
    serde_json::to_string_pretty(summary).unwrap_or_default()
}

/// Reads a `run.jsonl`: every line one event. A last line cut short (no newline, not JSON:
/// the run was killed while writing it) is left out; any other bad line is an error.
pub fn read_events(path: &Path) -> Result<Vec<RunEvent>, RecordError> {
    read_events_where(path, |_| true)
}

/// [`read_events`], keeping only the events `keep` accepts (every line is still checked).
pub fn read_events_where(
    path: &Path,
    keep: impl Fn(&RunEvent) -> bool,
) -> Result<Vec<RunEvent>, RecordError> {
    let mut events = Vec::new();
    for_each_event(path, |event| {
        if keep(&event) {
            events.push(event);
        }
    })?;
    Ok(events)
}

/// Streams a `run.jsonl`: `f` gets every event in order, checked as [`read_events`] checks
/// them, and nothing is held (a report of a long run reads it this way, twice). Returns how
/// many events there were.
pub fn for_each_event(path: &Path, mut f: impl FnMut(RunEvent)) -> Result<usize, RecordError> {
    for_each_event_dyn(path, &mut f)
}

/// [`for_each_event`], compiled once: the JSON parsing is not copied into every caller
/// (a copy per closure cost the binary about 40 KB each).
#[inline(never)]
fn for_each_event_dyn(path: &Path, f: &mut dyn FnMut(RunEvent)) -> Result<usize, RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::read(path, e))?;
    let mut reader = std::io::BufReader::new(file);
    let mut line = String::new();
    let mut last_state_t = f64::NEG_INFINITY;
    let mut count = 0;
    for number in 1.. {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .map_err(|e| RecordError::read(path, e))?;
        if n == 0 {
            break;
        }
        let complete = line.ends_with('\n');
        match serde_json::from_str::<RunEvent>(line.trim_end_matches('\n')) {
            Ok(event) => {
                let problem = event.problem().or_else(|| match &event {
                    RunEvent::State { t_secs, .. } if *t_secs < last_state_t => Some(format!(
                        "time goes back from {last_state_t} s to {t_secs} s"
                    )),
                    _ => None,
                });
                if let Some(message) = problem {
                    return Err(RecordError::Format {
                        path: path.to_path_buf(),
                        line: Some(number),
                        message,
                    });
                }
                if let RunEvent::State { t_secs, .. } = &event {
                    last_state_t = *t_secs;
                }
                count += 1;
                f(event);
            }
            Err(_) if !complete => break,
            Err(e) => {
                return Err(RecordError::Format {
                    path: path.to_path_buf(),
                    line: Some(number),
                    message: e.to_string(),
                });
            }
        }
    }
    Ok(count)
}

/// The `run.jsonl` of `run` in `dir`, once its method is one a run writes (the name is a
/// directory: `../x` must not leave `dir`).
pub fn run_events_path(dir: &Path, run: &RunRecord) -> Result<PathBuf, RecordError> {
    if !matches!(run.method.as_str(), "ik" | "rr" | "jt") {
        return Err(RecordError::Format {
            path: summary_path(dir),
            line: None,
            message: format!("runs: method `{}` is not ik, rr or jt", run.method),
        });
    }
    Ok(events_path(dir, &run.method))
}

/// The error for a `run.jsonl` that holds nothing although summary.json lists its run.
pub fn empty_log(path: &Path) -> RecordError {
    RecordError::Format {
        path: path.to_path_buf(),
        line: None,
        message: "empty: summary.json lists this run, but it recorded nothing".into(),
    }
}

/// Reads a run directory written by `urdraw draw … --out DIR`: the summary and every run's
/// events.
pub fn load(dir: &Path) -> Result<Run, RecordError> {
    let summary = read_summary(dir)?;
    let methods = summary
        .runs
        .iter()
        .map(|run| {
            let path = run_events_path(dir, run)?;
            // What a report reads: everything but the commands (one per tick).
            let events = read_events_where(&path, |e| !matches!(e, RunEvent::Command { .. }))?;
            if events.is_empty() {
                return Err(empty_log(&path));
            }
            Ok(MethodLog {
                method: run.method.clone(),
                events,
            })
        })
        .collect::<Result<_, RecordError>>()?;
    Ok(Run { summary, methods })
}

/// How far a run got: what `--resume` needs of its `run.jsonl`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Progress {
    /// The waypoints reached, in order.
    pub reached: Vec<String>,
    /// The joints of the last recorded state, rad.
    pub last_state: Option<[f64; 6]>,
}

/// Streams `path` for its [`Progress`] (nothing else is held: a long run's log is read in
/// constant memory).
pub fn progress(path: &Path) -> Result<Progress, RecordError> {
    let mut p = Progress::default();
    for_each_event(path, |e| match e {
        RunEvent::Waypoint { name, .. } => p.reached.push(name),
        RunEvent::State { q, .. } => p.last_state = Some(q),
        _ => {}
    })?;
    Ok(p)
}

/// The names of the waypoints reached in `events`, in order.
pub fn reached_waypoints(events: &[RunEvent]) -> Vec<&str> {
    events
        .iter()
        .filter_map(|e| match e {
            RunEvent::Waypoint { name, .. } => Some(name.as_str()),
            _ => None,
        })
        .collect()
}

/// The joints of the last recorded state in `events`, rad.
pub fn last_state(events: &[RunEvent]) -> Option<[f64; 6]> {
    events.iter().rev().find_map(|e| match e {
        RunEvent::State { q, .. } => Some(*q),
        _ => None,
    })
}
