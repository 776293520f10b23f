//! `run.jsonl`: one event per line, in time order, as the driver emits them
//! ([`urdraw_control::driver::Event`]), and [`RunLog`], the sink that writes them.
//!
//! Each line's keys are in alphabetical order (`{"duration_s":…,"event":"command","q":[…],"t":…}`),
//! as the files have always been written: a run written through these types is
//! byte-identical to one written before them.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize, Serializer};
use urdraw_control::driver::{Event, EventSink};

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
    /// A notice (damping engaged, …).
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

impl RunEvent {
    /// The event's time on the robot's clock, s.
    pub fn t_secs(&self) -> f64 {
        match self {
            RunEvent::Command { t_secs, .. }
            | RunEvent::State { t_secs, .. }
            | RunEvent::Waypoint { t_secs, .. }
            | RunEvent::Iteration { t_secs, .. }
            | RunEvent::Message { t_secs, .. }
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
            RunEvent::State { t_secs, q } => {
                map.serialize_entry("event", "state")?;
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
            RunEvent::Error { t_secs, message } => {
                map.serialize_entry("event", "error")?;
                map.serialize_entry("message", message)?;
                map.serialize_entry("t", t_secs)?;
            }
        }
        map.end()
    }
}

/// The sink that writes a run's events to its `run.jsonl` (buffered; call
/// [`RunLog::finish`]), and keeps them in memory when asked (for a report rendered without
/// reading the file back).
pub struct RunLog {
    path: Option<PathBuf>,
    out: Option<BufWriter<File>>,
    error: Option<std::io::Error>,
    kept: Option<Vec<RunEvent>>,
}

impl RunLog {
    /// A log written to `path` (the file is created or truncated), keeping the events in
    /// memory too when `keep`.
    pub fn create(path: &Path, keep: bool) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::write(path, source))?;
        Ok(Self {
            path: Some(path.to_path_buf()),
            out: Some(BufWriter::new(file)),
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

    /// A log that only keeps the events in memory (no file).
    pub fn in_memory() -> Self {
        Self {
            path: None,
            out: None,
            error: None,
            kept: Some(Vec::new()),
        }
    }

    /// Records one event.
    pub fn record(&mut self, event: RunEvent) {
        if let Some(out) = &mut self.out
            && self.error.is_none()
        {
            let written = serde_json::to_writer(&mut *out, &event)
                .map_err(std::io::Error::from)
                .and_then(|()| out.write_all(b"\n"));
            if let Err(e) = written {
                self.error = Some(e);
            }
        }
        if let Some(kept) = &mut self.kept {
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
        if let Some(mut out) = self.out {
            out.flush().map_err(|e| RecordError::write(&path, e))?;
        }
        Ok(self.kept.unwrap_or_default())
    }
}

impl EventSink for RunLog {
    fn event(&mut self, event: &Event<'_>) {
        self.record(RunEvent::from(event));
    }
}
