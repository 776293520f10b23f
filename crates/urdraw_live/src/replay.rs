//! A finished run for the live view's page, with a time scrubber: `urdraw report --serve DIR`.
//! Each method's states are read from its `run.jsonl` (streamed, never held whole) and made
//! into frames as a live run's are, 60 per second of robot time — fewer for a run over
//! [`MAX_FRAMES`] / 60 s, so that a replay holds at most [`MAX_FRAMES`] frames a method.

use std::path::{Path, PathBuf};

use serde_json::json;
use urdraw_record::{RecordError, RunEvent};

use crate::{FRAMES_PER_S, Framer, Scene};

/// The most frames a method's replay holds.
pub const MAX_FRAMES: usize = 36_000;

/// Why a run directory cannot be replayed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Its files could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// Its summary has no setup (an older urdraw wrote it).
    #[error("{}: summary.json has no setup (an older urdraw wrote it): nothing to replay", .0.display())]
    NoSetup(PathBuf),
    /// No method ran (a preflight that failed, a `--dry-run`).
    #[error("{}: no method ran (a failed preflight or a --dry-run): nothing to replay", .0.display())]
    NoRuns(PathBuf),
}

/// A finished run: its scene and, per method, a JSON document of its frames.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The scene (`mode` replay).
    pub scene: Scene,
    /// `(method, {"status", "error", "duration_s", "frames": [...]})` in the order they ran.
    pub methods: Vec<(String, String)>,
}

/// Reads the run in `dir`.
pub fn load(dir: &Path) -> Result<Replay, ReplayError> {
    let summary = urdraw_record::read_summary(dir)?;
    let setup = summary
        .setup
        .as_ref()
        .ok_or_else(|| ReplayError::NoSetup(dir.to_path_buf()))?;
    if summary.runs.is_empty() {
        return Err(ReplayError::NoRuns(dir.to_path_buf()));
    }
    let model = setup.dh_model()?;
    let tcp = setup.tool0_from_tcp()?;
    let board = setup.board()?;
    let safety = setup.safety(&model);
    let waypoints = summary.plan.iter().map(|w| (w.xyz_m, w.on_board));
    let mut scene = Scene {
        mode: "replay".into(),
        q_start: summary.start_joints,
        methods: summary.runs.iter().map(|r| r.method.clone()).collect(),
        ..Scene::new(&summary.task, &model, &safety, &board, waypoints)
    };
    if let Some(limits) = &setup.limits {
        scene.joint_speed_limit_rad_per_s = limits.joint_speed_rad_per_s;
        scene.tcp_speed_limit_m_per_s = limits.tcp_speed_m_per_s;
    }
    let mut methods = Vec::new();
    for run in &summary.runs {
        let step_secs = (1.0 / FRAMES_PER_S).max(run.duration_secs / MAX_FRAMES as f64);
        let mut framer = Framer::new(&model, &tcp, &board);
        let mut frames: Vec<String> = Vec::new();
        let mut last_t = f64::NEG_INFINITY;
        let mut pending = false;
        let path = urdraw_record::events_path(dir, &run.method);
        urdraw_record::for_each_event(&path, |event| match event {
            RunEvent::State { t_secs, q, f_n } => {
                framer.add(t_secs, &q.into(), f_n);
                pending = true;
                if t_secs - last_t >= step_secs && frames.len() < MAX_FRAMES {
                    if let Some(frame) = framer.frame() {
                        frames.push(frame.json);
                    }
                    last_t = t_secs;
                    pending = false;
                }
            }
            RunEvent::Waypoint { name, .. } => framer.reached(&name),
            RunEvent::Pen { colour, .. } => framer.pen(&colour),
            _ => {}
        })?;
        if pending && let Some(frame) = framer.frame() {
            frames.push(frame.json);
        }
        // The frames are JSON already: joined in, not parsed again.
        let document = format!(
            "{{\"status\":{},\"error\":{},\"duration_s\":{},\"frames\":[{}]}}",
            json!(run.status),
            json!(run.error),
            json!(run.duration_secs),
            frames.join(",")
        );
        methods.push((run.method.clone(), document));
    }
    Ok(Replay { scene, methods })
}
