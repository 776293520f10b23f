//! Watch it draw: a live 3-D view of a run in the browser, with a STOP button.
//!
//! # Overview
//!
//! - [`Scene`]: what does not change during a run — the arm's joint radii, the board, the
//!   safety box, the planned strokes, the limits — in `base`, metres.
//! - [`Hub`]: the run as the pages see it. A [`LiveSink`] (one per method's run, an
//!   [`EventSink`]) turns the driver's events into *frames* at most 60 a second of wall
//!   time — the arm's frame origins and pen tip from FK, joint angles and speeds, pen speed,
//!   the new ink, progress — and the hub sends each to every page. A page that connects (or
//!   reloads) first gets a `hello`: the scene, the ink so far and the newest frame.
//! - [`http::serve`]: a std-only HTTP/1.1 server: `GET /` the page (one self-contained HTML
//!   file, three.js inlined, no other request), `GET /events` the server-sent events
//!   (`hello`, `frame`, `method`, `message`, `end`), `POST /stop`, and for a finished run
//!   `GET /replay?method=M` its frames.
//! - [`replay::load`]: a finished run directory as a [`Hub`] in replay mode
//!   (`urdraw report --serve DIR`): the same page, with a time scrubber.
//!
//! STOP sets a flag that [`EventSink::cancelled`] reports: the driver asks before every
//! command, stops the robot and ends the run with "stopped by user". It is a convenience,
//! not a safety function: the pendant's emergency stop is.
//!
//! Memory is bounded: a page's queue holds at most [`QUEUE`] frames (a page that does not
//! keep up loses frames, never slows the run); the ink kept for pages that connect later is
//! thinned to one point every [`INK_SPACING_M`] and at most [`MAX_INK_POINTS`].
//!
//! # Example
//!
//! ```
//! use urdraw_live::{Hub, Scene};
//!
//! let hub = Hub::new(&Scene::default());
//! assert!(!hub.stop_requested());
//! hub.request_stop();
//! assert!(hub.stop_requested());
//! ```

pub mod http;
pub mod pendant;
pub mod replay;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::json;
use urdraw_control::plan::Plan;
use urdraw_control::safety::SafetyConfig;
use urdraw_control::{DriveOptions, Event, EventSink, MotionLimits};
use urdraw_kin::frame::table_from_base;
use urdraw_kin::{DhModel, JointVector, Point, Pose, Tcp, Tool0, Vec3, fk};
use urdraw_robot::{Board, DEFAULT_INK_DISTANCE_M};

/// Frames sent per second of wall time, at most.
pub const FRAMES_PER_S: f64 = 60.0;
/// How many frames a page's queue holds before it loses the newest.
pub const QUEUE: usize = 256;
/// The ink kept for later pages: one point every this many metres of a line.
pub const INK_SPACING_M: f64 = 2e-4;
/// The most ink points kept for later pages (a page that watched from the start has all).
pub const MAX_INK_POINTS: usize = 500_000;

/// What a run draws, in `base` (m): fixed for the run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Scene {
    /// `live` (a run under way) or `replay` (a finished run).
    pub mode: String,
    /// `t`, `image`, … .
    pub task: String,
    /// The model's name.
    pub model: String,
    /// The radius of each joint's body, m (the safety cell's spheres): the arm's capsules.
    pub joint_radii_m: [f64; 6],
    /// The safety box's eight corners in `base`, m (it is axis-aligned in `table`).
    pub box_corners_m: Vec<[f64; 3]>,
    /// The board frame in `base`, by rows.
    pub base_from_board: [[f64; 4]; 4],
    /// The board's extent around the planned strokes in its own x, y, m: `[min, max]`.
    pub board_extent_m: [[f64; 2]; 2],
    /// The planned pen-down strokes in `base`, m.
    pub strokes_m: Vec<Vec<[f64; 3]>>,
    /// The arm's configuration at the start, rad.
    pub q_start: [f64; 6],
    /// Joint speed limits, rad/s.
    pub joint_speed_limit_rad_per_s: [f64; 6],
    /// Joint position limits, rad: `[min, max]` per joint.
    pub joint_limits_rad: [[f64; 2]; 6],
    /// Pen speed limit, m/s.
    pub tcp_speed_limit_m_per_s: f64,
    /// The planned duration of a method's run, s, when known.
    pub planned_duration_s: Option<f64>,
    /// The methods that run, in order.
    pub methods: Vec<String>,
}

impl Scene {
    /// The scene of `waypoints` (the pen in `base`, m, and whether it touches the board) on
    /// `board`, for `model` in `safety`'s cell: `mode` live, the model's joint limits and
    /// speed limits, no start, duration or method yet (set them with struct update syntax).
    pub fn new(
        task: &str,
        model: &DhModel,
        safety: &SafetyConfig,
        board: &Board,
        waypoints: impl IntoIterator<Item = ([f64; 3], bool)>,
    ) -> Scene {
        let base_from_table = table_from_base().inverse();
        let (lo, hi) = (safety.box_min_in_table_m, safety.box_max_in_table_m);
        let box_corners_m = (0..8)
            .map(|i| {
                let c = Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                (base_from_table * Point::new(c)).coords.into()
            })
            .collect();
        let mut strokes_m: Vec<Vec<[f64; 3]>> = Vec::new();
        let mut previous_down = false;
        for (xyz, on_board) in waypoints {
            if on_board {
                if !previous_down {
                    strokes_m.push(Vec::new());
                }
                if let Some(s) = strokes_m.last_mut() {
                    s.push(xyz);
                }
            }
            previous_down = on_board;
        }
        let on_board: Vec<Vec3> = strokes_m
            .iter()
            .flatten()
            .map(|p| board.to_board(&Point::new(Vec3::from(*p))).coords)
            .collect();
        let (mut min, mut max) = ([0.0f64; 2], [0.0f64; 2]);
        if let Some(first) = on_board.first() {
            min = [first.x, first.y];
            max = min;
        }
        for p in &on_board {
            min = [min[0].min(p.x), min[1].min(p.y)];
            max = [max[0].max(p.x), max[1].max(p.y)];
        }
        // 20 mm of board around the strokes, and at least 100 mm square.
        let pad = |lo: f64, hi: f64| {
            let grow = ((0.1 - (hi - lo)).max(0.0) / 2.0).max(0.02);
            [lo - grow, hi + grow]
        };
        let (x, y) = (pad(min[0], max[0]), pad(min[1], max[1]));
        let m = board.base_from_board.to_matrix();
        let limits = model.limits();
        Scene {
            mode: "live".into(),
            task: task.into(),
            model: model.name().into(),
            joint_radii_m: safety.joint_radii_m,
            box_corners_m,
            base_from_board: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
            board_extent_m: [[x[0], y[0]], [x[1], y[1]]],
            strokes_m,
            q_start: [0.0; 6],
            joint_speed_limit_rad_per_s: safety.speed_limit_rad_per_s,
            joint_limits_rad: std::array::from_fn(|i| {
                [limits.position_min_rad[i], limits.position_max_rad[i]]
            }),
            tcp_speed_limit_m_per_s: MotionLimits::default().tcp_speed_m_per_s,
            planned_duration_s: None,
            methods: Vec::new(),
        }
    }

    /// The scene of `plan` run from `q_start` by `methods`, `options` the first's (its
    /// speed limits), planned to take `planned_duration_secs`.
    #[allow(clippy::too_many_arguments)] // the run's parts, each of a different kind
    pub fn of_plan(
        task: &str,
        model: &DhModel,
        safety: &SafetyConfig,
        plan: &Plan,
        q_start: &JointVector,
        options: &DriveOptions,
        planned_duration_secs: Option<f64>,
        methods: &[&str],
    ) -> Scene {
        let waypoints = plan
            .waypoints
            .iter()
            .map(|w| (w.base_from_tcp.translation().into(), w.on_board));
        Scene {
            q_start: std::array::from_fn(|i| q_start[i]),
            joint_speed_limit_rad_per_s: options.limits.joint_speed_rad_per_s,
            tcp_speed_limit_m_per_s: options.limits.tcp_speed_m_per_s,
            planned_duration_s: planned_duration_secs,
            methods: methods.iter().map(|m| m.to_string()).collect(),
            ..Scene::new(task, model, safety, &plan.board, waypoints)
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What the hub keeps for pages that connect later.
#[derive(Default)]
struct Shared {
    scene_json: String,
    method: Option<String>,
    /// The ink of the current method's run, thinned, in `base`.
    ink: Vec<Vec<[f64; 3]>>,
    /// Each ink line's colour, `#rrggbb` ("" for the page's own ink colour).
    ink_colours: Vec<String>,
    ink_points: usize,
    last_frame: Option<String>,
    ended: Option<String>,
    pages: Vec<SyncSender<Arc<str>>>,
    /// A finished run's frames per method (replay mode).
    replay: Vec<(String, Arc<str>)>,
    /// The controller's status, for the pendant (a JSON object).
    status: Option<String>,
    /// The controller a pendant page drives.
    pendant: Option<Arc<dyn pendant::Pendant>>,
}

/// The run as the pages see it; shared by the sinks and the server.
pub struct Hub {
    shared: Mutex<Shared>,
    stop: AtomicBool,
}

impl Hub {
    /// A hub for `scene`, no page connected yet.
    pub fn new(scene: &Scene) -> Arc<Hub> {
        Arc::new(Hub {
            shared: Mutex::new(Shared {
                scene_json: serde_json::to_string(scene).unwrap_or_else(|_| "{}".into()),
                ..Shared::default()
            }),
            stop: AtomicBool::new(false),
        })
    }

    /// A hub that shows the finished run `replay` (nothing to stop).
    pub fn replay(replay: replay::Replay) -> Arc<Hub> {
        let hub = Hub::new(&replay.scene);
        {
            let mut s = lock(&hub.shared);
            s.replay = replay
                .methods
                .into_iter()
                .map(|(m, doc)| (m, Arc::from(doc)))
                .collect();
            s.ended = Some(json!({"status": "replay", "message": ""}).to_string());
        }
        hub
    }

    /// The controller the pendant's page drives.
    pub fn set_pendant(&self, pendant: Arc<dyn pendant::Pendant>) {
        lock(&self.shared).pendant = Some(pendant);
    }

    /// The controller's status changed (a JSON object): to every page, and kept for later ones.
    pub fn set_status(&self, status: &str) {
        let mut s = lock(&self.shared);
        s.status = Some(status.to_string());
        Hub::send_locked(&mut s, "status", status);
    }

    /// A pendant action from a page: the reply, or why it cannot be done.
    pub fn pendant_act(&self, query: &str) -> Result<String, String> {
        let action = pendant::Action::parse(query)?;
        let pendant = lock(&self.shared)
            .pendant
            .clone()
            .ok_or("this page has no pendant (urdraw sim-server --pendant)")?;
        pendant.act(&action)
    }

    /// A finished run's frames of `method` (a JSON document), in replay mode.
    pub fn replay_of(&self, method: &str) -> Option<Arc<str>> {
        lock(&self.shared)
            .replay
            .iter()
            .find(|(m, _)| m == method)
            .map(|(_, doc)| Arc::clone(doc))
    }

    /// Whether a page pressed STOP.
    pub fn stop_requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// STOP: every sink now reports [`EventSink::cancelled`].
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
        self.send(
            "message",
            json!({"text": "STOP pressed: stopping the robot"}).to_string(),
        );
    }

    /// A sink for the run of `method` (its ink starts afresh) with `model`, `tool0_from_tcp`,
    /// on `board`.
    pub fn sink(
        self: &Arc<Self>,
        method: &str,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        board: &Board,
    ) -> LiveSink {
        {
            let mut s = lock(&self.shared);
            s.method = Some(method.to_string());
            s.ink.clear();
            s.ink_colours.clear();
            s.ink_points = 0;
            s.last_frame = None;
        }
        self.send("method", json!({ "method": method }).to_string());
        LiveSink {
            hub: Arc::clone(self),
            framer: Framer::new(model, tool0_from_tcp, board),
            last_sent: None,
        }
    }

    /// The run is over: `status` (`ok`, `failed`, `stopped`) and its message, with the wall
    /// clock's time of the end (`at_unix_ms`: a page on the same machine can tell how long
    /// urdraw took to stop apart from how long the browser took to show it).
    pub fn end(&self, status: &str, message: &str) {
        let at_unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        let data =
            json!({ "status": status, "message": message, "at_unix_ms": at_unix_ms }).to_string();
        lock(&self.shared).ended = Some(data.clone());
        self.send("end", data);
    }

    /// Sends one event to every page; a page whose queue is full loses it.
    fn send(&self, event: &str, data: String) {
        Hub::send_locked(&mut lock(&self.shared), event, &data);
    }

    fn send_locked(s: &mut Shared, event: &str, data: &str) {
        let text: Arc<str> = format!("event: {event}\ndata: {data}\n\n").into();
        s.pages
            .retain(|page| match page.try_send(Arc::clone(&text)) {
                Ok(()) | Err(TrySendError::Full(_)) => true,
                Err(TrySendError::Disconnected(_)) => false,
            });
    }

    /// A new page: the `hello` it starts with, and its queue.
    fn subscribe(&self) -> (String, Receiver<Arc<str>>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let mut s = lock(&self.shared);
        s.pages.push(tx);
        let hello = format!(
            "{{\"scene\":{},\"method\":{},\"ink\":{},\"ink_colours\":{},\"frame\":{},\"end\":{},\"status\":{}}}",
            s.scene_json,
            serde_json::to_string(&s.method).unwrap_or_else(|_| "null".into()),
            serde_json::to_string(&s.ink).unwrap_or_else(|_| "[]".into()),
            serde_json::to_string(&s.ink_colours).unwrap_or_else(|_| "[]".into()),
            s.last_frame.as_deref().unwrap_or("null"),
            s.ended.as_deref().unwrap_or("null"),
            s.status.as_deref().unwrap_or("null"),
        );
        (format!("event: hello\ndata: {hello}\n\n"), rx)
    }
}

/// A run's states made into frames: the arm's frame origins and pen tip (FK), the largest
/// joint and pen speeds since the last frame, the ink since then (thinned), progress.
pub(crate) struct Framer {
    model: DhModel,
    tool0_from_tcp: Pose<Tool0, Tcp>,
    board: Board,
    /// The newest state: `(t s, q rad, pen in base m)`.
    previous: Option<(f64, JointVector, Vec3)>,
    t_start: Option<f64>,
    /// The largest joint speeds since the last frame, rad/s.
    joint_speed: [f64; 6],
    /// The largest pen speed since the last frame, m/s.
    pen_speed: f64,
    /// Ink since the last frame: `[line, x, y, z]`.
    new_ink: Vec<[f64; 4]>,
    /// The colour of the pen in the holder (a drawing of several pens), `#rrggbb`.
    colour: Option<String>,
    /// The colours of the lines begun since the last frame, when there is a pen colour.
    new_colours: Vec<(usize, String)>,
    pen_down: bool,
    last_ink: Option<Vec3>,
    line: usize,
    lines: usize,
    waypoint: String,
    waypoints_reached: usize,
    /// The largest contact force since the last frame, N (`None`: no state carried one).
    contact_force_n: Option<f64>,
}

impl Framer {
    pub(crate) fn new(model: &DhModel, tool0_from_tcp: &Pose<Tool0, Tcp>, board: &Board) -> Framer {
        Framer {
            model: model.clone(),
            tool0_from_tcp: *tool0_from_tcp,
            board: *board,
            previous: None,
            t_start: None,
            joint_speed: [0.0; 6],
            pen_speed: 0.0,
            new_ink: Vec::new(),
            colour: None,
            new_colours: Vec::new(),
            pen_down: false,
            last_ink: None,
            line: 0,
            lines: 0,
            waypoint: String::new(),
            waypoints_reached: 0,
            contact_force_n: None,
        }
    }

    /// The state at `t_secs`, with its contact force when the backend knows it.
    pub(crate) fn add(&mut self, t_secs: f64, q: &JointVector, contact_force_n: Option<f64>) {
        let pen = fk::base_from_tcp(&self.model, &self.tool0_from_tcp, q).translation();
        self.t_start.get_or_insert(t_secs);
        if let Some((t0, q0, p0)) = &self.previous {
            let dt = t_secs - t0;
            if dt > 0.0 {
                for i in 0..6 {
                    self.joint_speed[i] = self.joint_speed[i].max((q[i] - q0[i]).abs() / dt);
                }
                self.pen_speed = self.pen_speed.max((pen - p0).norm() / dt);
            }
        }
        self.previous = Some((t_secs, *q, pen));
        if let Some(f) = contact_force_n {
            self.contact_force_n = Some(self.contact_force_n.map_or(f, |g| g.max(f)));
        }
        // The ink, as the run's trace sees it, thinned for the pages.
        let on_board = self.board.to_board(&Point::new(pen)).coords;
        let down = urdraw_robot::inks(on_board.z, contact_force_n, DEFAULT_INK_DISTANCE_M);
        if down {
            let new_line = !self.pen_down;
            if new_line {
                self.line = self.lines;
                self.lines += 1;
                if let Some(colour) = &self.colour {
                    self.new_colours.push((self.line, colour.clone()));
                }
            }
            let far = self
                .last_ink
                .is_none_or(|last| (pen - last).norm() >= INK_SPACING_M);
            if new_line || far {
                self.new_ink.push([self.line as f64, pen.x, pen.y, pen.z]);
                self.last_ink = Some(pen);
            }
        }
        self.pen_down = down;
    }

    /// The pen in the holder is now the one of `colour` (`#rrggbb`): the ink from here on.
    pub(crate) fn pen(&mut self, colour: &str) {
        self.colour = Some(colour.to_string());
    }

    pub(crate) fn reached(&mut self, waypoint: &str) {
        self.waypoint = waypoint.to_string();
        self.waypoints_reached += 1;
    }

    /// The frame of the newest state (JSON), the ink it carries and the colours of the ink
    /// lines it begins; the speeds start afresh. None before the first state.
    pub(crate) fn frame(&mut self) -> Option<Frame> {
        let (t_secs, q, pen) = self.previous?;
        let mut points: Vec<[f64; 3]> = vec![[0.0; 3]];
        points.extend(
            fk::joint_origins(&self.model, &q)
                .iter()
                .map(|p| <[f64; 3]>::from(p.coords)),
        );
        points.push(pen.into());
        let ink = std::mem::take(&mut self.new_ink);
        let colours = std::mem::take(&mut self.new_colours);
        let frame = json!({
            "t": t_secs,
            "elapsed": t_secs - self.t_start.unwrap_or(t_secs),
            "q": q.as_slice(),
            "qd": self.joint_speed,
            "pen_speed": self.pen_speed,
            "points": points,
            "ink": ink,
            "ink_colours": colours,
            "strokes_drawn": self.lines,
            "waypoint": self.waypoint,
            "waypoints_reached": self.waypoints_reached,
            "f_n": self.contact_force_n,
        })
        .to_string();
        self.joint_speed = [0.0; 6];
        self.pen_speed = 0.0;
        self.contact_force_n = None;
        Some(Frame {
            json: frame,
            ink,
            colours,
        })
    }
}

/// One frame of a [`Framer`].
pub(crate) struct Frame {
    /// What the pages get.
    pub(crate) json: String,
    /// Its ink: `[line, x, y, z]`.
    pub(crate) ink: Vec<[f64; 4]>,
    /// The colours of the lines it begins.
    pub(crate) colours: Vec<(usize, String)>,
}

/// One method's run as frames for the pages: an [`EventSink`] beside the run's log.
pub struct LiveSink {
    hub: Arc<Hub>,
    framer: Framer,
    last_sent: Option<Instant>,
}

impl LiveSink {
    /// Sends the frame of the newest state (with the ink since the last frame), and keeps
    /// its ink for pages that connect later — both under one lock, so that a page's `hello`
    /// holds exactly the ink of the frames before it.
    fn publish(&mut self) {
        let Some(Frame {
            json: frame,
            ink,
            colours,
        }) = self.framer.frame()
        else {
            return;
        };
        self.last_sent = Some(Instant::now());
        let mut s = lock(&self.hub.shared);
        for [line, x, y, z] in ink {
            if s.ink_points >= MAX_INK_POINTS {
                break;
            }
            let line = line as usize;
            while s.ink.len() <= line {
                s.ink.push(Vec::new());
            }
            s.ink[line].push([x, y, z]);
            s.ink_points += 1;
        }
        // Kept for the lines kept (bounded as they are).
        for (line, colour) in colours {
            if line < s.ink.len() {
                if s.ink_colours.len() <= line {
                    s.ink_colours.resize(line + 1, String::new());
                }
                s.ink_colours[line] = colour;
            }
        }
        s.last_frame = Some(frame.clone());
        Hub::send_locked(&mut s, "frame", &frame);
    }
}

impl Drop for LiveSink {
    /// The run's last state and ink, even when the last frame went out less than a
    /// sixtieth of a second before.
    fn drop(&mut self) {
        self.publish();
    }
}

impl EventSink for LiveSink {
    fn event(&mut self, event: &Event<'_>) {
        match event {
            Event::State(state) => {
                self.framer
                    .add(state.t_secs, &state.q, state.contact_force_n);
                let due = self
                    .last_sent
                    .is_none_or(|t| t.elapsed() >= Duration::from_secs_f64(1.0 / FRAMES_PER_S));
                if due {
                    self.publish();
                }
            }
            Event::Waypoint { report, .. } => self.framer.reached(&report.name),
            Event::Pen { span, .. } => self.framer.pen(&span.colour),
            Event::Message { text, .. } => self
                .hub
                .send("message", json!({ "text": text }).to_string()),
            Event::Error { message, .. } => self.hub.send(
                "message",
                json!({ "text": message, "error": true }).to_string(),
            ),
            Event::Command { .. } | Event::Iteration { .. } => {}
        }
    }

    fn cancelled(&self) -> bool {
        self.hub.stop_requested()
    }
}
