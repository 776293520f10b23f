//! `run.jsonl`: one event per line, in time order, as a run emits them
//! ([`urdraw_control::Event`]), and [`RunLog`], the sink that writes them.
//!
//! Each line's keys are in alphabetical order (`{"duration_s":…,"event":"command","q":[…],"t":…}`),
//! as the files have always been written: a run written through these types is
//! byte-identical to one written before them.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use urdraw_control::{Event, EventSink};

use crate::RecordError;
use crate::summary::joints;

/// One line of `run.jsonl`. Times are the robot's clock, s.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "event", rename_all = "lowercase", deny_unknown_fields)]
pub enum RunEvent {
    /// A move sent to the robot.
    Command {
        /// When it was sent, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// The joint target, rad.
        q: [f64; 6],
        /// The move's duration, s.
        #[serde(rename = "duration_s")]
        duration_secs: f64,
    },
    /// A recorded robot state (500 Hz on the simulator).
    State {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// The joints, rad.
        q: [f64; 6],
        /// The pen's contact force, N, when the robot models or measures one (absent
        /// otherwise, and in runs before it was recorded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        f_n: Option<f64>,
    },
    /// A waypoint reached.
    Waypoint {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// Its name.
        name: String,
        /// `d_SO3` at arrival.
        d_so3: f64,
        /// `d_R3` at arrival, m.
        d_r3_m: f64,
        /// Controller steps on the leg.
        iterations: usize,
    },
    /// A controller iteration's pose error, before its move.
    Iteration {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// The waypoint whose leg it is on.
        waypoint: String,
        /// The linear error `|v|`, m.
        v_m: f64,
        /// The angular error `|w|`, rad.
        w_rad: f64,
    },
    /// A pen starts drawing (a drawing of several pens): at its first waypoint, before the
    /// hold of a pen change.
    Pen {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// Which pen: its index among the drawing's pens (`summary.json`'s `pens`, 0-based).
        pen: usize,
        /// Its colour, `#rrggbb`.
        colour: String,
        /// `pen 2 of 3 (#d62728)`.
        label: String,
        /// Whether the arm stopped for it to be put in (a pen change).
        change: bool,
    },
    /// A notice (damping engaged, a pen change, …).
    Message {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// The text.
        text: String,
    },
    /// Why the run stopped.
    Error {
        /// When, s.
        #[serde(rename = "t")]
        t_secs: f64,
        /// The one-line reason.
        message: String,
    },
}

/// The largest time a record may hold, s (about 31 years).
pub const MAX_TIME_SECS: f64 = 1e9;

/// The largest joint angle a record may hold, rad: sixteen turns, beyond any UR's ±2π.
pub const MAX_JOINT_RAD: f64 = 100.0;

impl RunEvent {
    /// What makes the event unusable, if anything: a time that is not finite or beyond
    /// `MAX_TIME_SECS` (10⁹ s),
    /// joints that are not finite or beyond `MAX_JOINT_RAD` (100 rad), errors that are not finite
    /// and non-negative.
    pub fn problem(&self) -> Option<String> {
        // Times are the robot's clock from the run's start: a controller's states may come a
        // little before its first command (negative), never a lifetime away.
        let t = self.t_secs();
        if !(t.is_finite() && t.abs() <= MAX_TIME_SECS) {
            return Some(format!(
                "time {} s is not a time of the run (finite, within ±1e9 s)",
                urdraw_kin::math::short(t)
            ));
        }
        let joints = match self {
            RunEvent::Command { q, .. } | RunEvent::State { q, .. } => Some(q),
            _ => None,
        };
        if let Some(q) = joints
            && let Some((i, v)) = q
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && v.abs() <= MAX_JOINT_RAD))
        {
            return Some(format!(
                "joint {} = {} rad is not a joint angle (finite, within ±{MAX_JOINT_RAD} rad)",
                i + 1,
                urdraw_kin::math::short(*v)
            ));
        }
        let sizes: &[f64] = match self {
            RunEvent::Waypoint { d_so3, d_r3_m, .. } => &[*d_so3, *d_r3_m],
            RunEvent::Iteration { v_m, w_rad, .. } => &[*v_m, *w_rad],
            RunEvent::State { f_n: Some(f), .. } => std::slice::from_ref(f),
            RunEvent::Command { duration_secs, .. } => std::slice::from_ref(duration_secs),
            _ => &[],
        };
        sizes
            .iter()
            .find(|v| !(v.is_finite() && **v >= 0.0))
            .map(|v| format!("{} is not a finite number ≥ 0", urdraw_kin::math::short(*v)))
    }

    /// The event's time on the robot's clock, s.
    pub fn t_secs(&self) -> f64 {
        match self {
            RunEvent::Command { t_secs, .. }
            | RunEvent::State { t_secs, .. }
            | RunEvent::Waypoint { t_secs, .. }
            | RunEvent::Iteration { t_secs, .. }
            | RunEvent::Message { t_secs, .. }
            | RunEvent::Pen { t_secs, .. }
            | RunEvent::Error { t_secs, .. } => *t_secs,
        }
    }
}

/// The joints of a command or state as recorded: rounded to 0.1 nrad (0.1 nm of pen at a
/// metre's reach), which prints in about 12 digits instead of 17 — the two events of every
/// control tick are most of a run's log (a 10-minute drawing: 75 MB instead of 100 MB).
fn recorded_joints(q: &urdraw_kin::JointVector) -> [f64; 6] {
    joints(q).map(|v| (v * 1e10).round() / 1e10)
}

/// A force as recorded: rounded to a micronewton.
fn recorded_force(f: f64) -> f64 {
    (f * 1e6).round() / 1e6
}

/// A time as recorded: rounded to a nanosecond (a tick's multiple then prints short).
fn recorded_time(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

impl From<&Event<'_>> for RunEvent {
    fn from(event: &Event<'_>) -> Self {
        match event {
            Event::Command {
                t_secs,
                q,
                duration_secs,
            } => RunEvent::Command {
                t_secs: recorded_time(*t_secs),
                q: recorded_joints(q),
                duration_secs: recorded_time(*duration_secs),
            },
            Event::State(s) => RunEvent::State {
                t_secs: recorded_time(s.t_secs),
                q: recorded_joints(&s.q),
                f_n: s.contact_force_n.map(recorded_force),
            },
            Event::Waypoint { t_secs, report } => RunEvent::Waypoint {
                t_secs: recorded_time(*t_secs),
                name: report.name.clone(),
                d_so3: report.d_so3,
                d_r3_m: report.d_r3_m,
                iterations: report.iterations,
            },
            Event::Iteration {
                t_secs,
                waypoint,
                err,
            } => RunEvent::Iteration {
                t_secs: recorded_time(*t_secs),
                waypoint: (*waypoint).to_string(),
                v_m: err.v_m,
                w_rad: err.w_rad,
            },
            Event::Pen { t_secs, span } => RunEvent::Pen {
                t_secs: recorded_time(*t_secs),
                pen: span.pen,
                colour: span.colour.clone(),
                label: span.label.clone(),
                change: span.change,
            },
            Event::Message { t_secs, text } => RunEvent::Message {
                t_secs: recorded_time(*t_secs),
                text: (*text).to_string(),
            },
            Event::Error { t_secs, message } => RunEvent::Error {
                t_secs: recorded_time(*t_secs),
                message: (*message).to_string(),
            },
        }
    }
}

impl Serialize for RunEvent {
    /// Keys in alphabetical order, `event` among them (see the module docs).
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        match self {
            RunEvent::Command {
                t_secs,
                q,
                duration_secs,
            } => {
                map.serialize_entry("duration_s", duration_secs)?;
                map.serialize_entry("event", "command")?;
                map.serialize_entry("q", q)?;
                map.serialize_entry("t", t_secs)?;
            }
            RunEvent::State { t_secs, q, f_n } => {
                map.serialize_entry("event", "state")?;
                if let Some(f) = f_n {
                    map.serialize_entry("f_n", f)?;
                }
                map.serialize_entry("q", q)?;
                map.serialize_entry("t", t_secs)?;
            }
            RunEvent::Waypoint {
                t_secs,
                name,
                d_so3,
                d_r3_m,
                iterations,
            } => {
                map.serialize_entry("d_r3_m", d_r3_m)?;
                map.serialize_entry("d_so3", d_so3)?;
                map.serialize_entry("event", "waypoint")?;
                map.serialize_entry("iterations", iterations)?;
                map.serialize_entry("name", name)?;
                map.serialize_entry("t", t_secs)?;
            }
            RunEvent::Iteration {
                t_secs,
                waypoint,
                v_m,
                w_rad,
            } => {
                map.serialize_entry("event", "iteration")?;
                map.serialize_entry("t", t_secs)?;
                map.serialize_entry("v_m", v_m)?;
                map.serialize_entry("w_rad", w_rad)?;
                map.serialize_entry("waypoint", waypoint)?;
            }
            RunEvent::Message { t_secs, text } => {
                map.serialize_entry("event", "message")?;
                map.serialize_entry("t", t_secs)?;
                map.serialize_entry("text", text)?;
            }
            RunEvent::Pen {
                t_secs,
                pen,
                colour,
                label,
                change,
            } => {
                map.serialize_entry("change", change)?;
                map.serialize_entry("colour", colour)?;
                map.serialize_entry("event", "pen")?;
                map.serialize_entry("label", label)?;
                map.serialize_entry("pen", pen)?;
                map.serialize_entry("t", t_secs)?;
            }
            RunEvent::Error { t_secs, message } => {
                map.serialize_entry("event", "error")?;
                map.serialize_entry("message", message)?;
                map.serialize_entry("t", t_secs)?;
            }
        }
        map.end()
    }
}

/// How many bytes of whole lines a [`RunLog`] holds before it writes them (64 KiB).
pub const FLUSH_BYTES: usize = 64 * 1024;

/// The sink that writes a run's events to its `run.jsonl` (buffered; call
/// [`RunLog::finish`]), and keeps them in memory when asked (for a report rendered without
/// reading the file back).
pub struct RunLog {
    path: Option<PathBuf>,
    /// The file and the whole lines not yet written to it.
    out: Option<(File, Vec<u8>)>,
    error: Option<std::io::Error>,
    kept: Option<Vec<RunEvent>>,
}

impl RunLog {
    /// A log written to `path` (the file is created or truncated), keeping the events a report
    /// reads (all but the commands) in memory too when `keep`.
    pub fn create(path: &Path, keep: bool) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::write(path, source))?;
        Ok(Self {
            path: Some(path.to_path_buf()),
            out: Some((file, Vec::with_capacity(FLUSH_BYTES))),
            error: None,
            kept: keep.then(Vec::new),
        })
    }

    /// A log that writes and keeps nothing (a run with neither `--out` nor a report).
    pub fn discard() -> Self {
        Self {
            path: None,
            out: None,
            error: None,
            kept: None,
        }
    }

    /// A log that only keeps the events a report reads (all but the commands) in memory (no
    /// file).
    pub fn in_memory() -> Self {
        Self {
            path: None,
            out: None,
            error: None,
            kept: Some(Vec::new()),
        }
    }

    /// Records one event. Lines reach the file whole, every [`FLUSH_BYTES`] and at every
    /// waypoint, message or error, so a run killed midway leaves a file whose every line
    /// parses, up to its last waypoint at least.
    pub fn record(&mut self, event: RunEvent) {
        if let Some((file, pending)) = &mut self.out
            && self.error.is_none()
        {
            let urgent = matches!(
                event,
                RunEvent::Waypoint { .. }
                    | RunEvent::Message { .. }
                    | RunEvent::Pen { .. }
                    | RunEvent::Error { .. }
            );
            let written = serde_json::to_writer(&mut *pending, &event)
                .map_err(std::io::Error::from)
                .and_then(|()| {
                    pending.push(b'\n');
                    if urgent || pending.len() >= FLUSH_BYTES {
                        file.write_all(pending)?;
                        pending.clear();
                    }
                    Ok(())
                });
            if let Err(e) = written {
                self.error = Some(e);
            }
        }
        // Kept for a report, which reads everything but the commands (one per tick, as many
        // as the states).
        if let Some(kept) = &mut self.kept
            && !matches!(event, RunEvent::Command { .. })
        {
            kept.push(event);
        }
    }

    /// Flushes the file; returns the events kept (none unless asked for). The first write
    /// error, if any, is returned here.
    pub fn finish(self) -> Result<Vec<RunEvent>, RecordError> {
        let path = self.path.unwrap_or_default();
        if let Some(e) = self.error {
            return Err(RecordError::write(&path, e));
        }
        if let Some((mut file, pending)) = self.out {
            file.write_all(&pending)
                .and_then(|()| file.flush())
                .map_err(|e| RecordError::write(&path, e))?;
        }
        Ok(self.kept.unwrap_or_default())
    }
}

impl EventSink for RunLog {
    fn event(&mut self, event: &Event<'_>) {
        self.record(RunEvent::from(event));
    }
}
