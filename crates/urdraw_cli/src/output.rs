//! What the CLI prints and the files it writes besides the run record: the waypoint and
//! drawing tables, the totals, `drawing.svg`, progress bars.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, TrySendError};
use std::sync::{Mutex, PoisonError};

use urdraw_control::controller::Method;
use urdraw_control::plan::Plan;
use urdraw_control::{Event, EventSink, RunReport, RunStatus, WaypointReport};
use urdraw_record::RunLog;
use urdraw_report::svg as svg_out;

use crate::config::{MAX_PEN_CHANGE_WAIT_S, PenChangeWait};
use crate::error::Stdout;

/// One method's outcome as printed: its report and how many ink polylines it left.
pub struct Printed<'a> {
    /// The driver's report.
    pub report: &'a RunReport,
    /// Ink polylines.
    pub ink_strokes: usize,
}

/// The waypoint tables of the T: errors, then iterations and time, per method.
pub fn print_t_tables(reports: &[Printed<'_>], plan: &Plan) -> Result<(), Stdout> {
    print_waypoint_table(reports, plan, ["d_SO3", "d_R3 m"], |wr| match wr {
        Some(wr) if wr.reached => format!(" {:>11.2e} {:>11.2e}", wr.d_so3, wr.d_r3_m),
        Some(_) => format!(" {:>11} {:>11}", "failed", ""),
        None => format!(" {:>11} {:>11}", "-", "-"),
    })?;
    print_waypoint_table(reports, plan, ["iter", "time s"], |wr| match wr {
        Some(wr) => format!(" {:>11} {:>11.3}", wr.iterations, wr.time_secs),
        None => format!(" {:>11} {:>11}", "-", "-"),
    })
}

/// One row per waypoint, two columns per method (`columns`, each prefixed with the method).
fn print_waypoint_table(
    reports: &[Printed<'_>],
    plan: &Plan,
    columns: [&str; 2],
    cells: impl Fn(Option<&WaypointReport>) -> String,
) -> Result<(), Stdout> {
    let mut header = format!("{:<16}", "waypoint");
    for p in reports {
        let m = p.report.method.name().to_uppercase();
        header.push_str(&format!(
            " {:>11} {:>11}",
            format!("{m} {}", columns[0]),
            format!("{m} {}", columns[1])
        ));
    }
    outln!("{header}")?;
    for (i, w) in plan.waypoints.iter().enumerate() {
        let mut row = format!("{:<16}", w.name);
        for p in reports {
            row.push_str(&cells(p.report.waypoints.get(i)));
        }
        outln!("{row}")?;
    }
    outln!()
}

/// One row per method for a drawing: waypoints reached, largest errors, deviation, effort.
pub fn print_drawing_table(reports: &[Printed<'_>], plan: &Plan) -> Result<(), Stdout> {
    outln!(
        "{:<6} {:>10} {:>11} {:>11} {:>11} {:>10} {:>10}",
        "method",
        "reached",
        "max d_SO3",
        "max d_R3 m",
        "dev mm",
        "iter",
        "time s"
    )?;
    for p in reports {
        let r = p.report;
        let reached = r.waypoints.iter().filter(|w| w.reached).count();
        let max_so3 = r.waypoints.iter().map(|w| w.d_so3).fold(0.0, f64::max);
        let max_r3 = r.waypoints.iter().map(|w| w.d_r3_m).fold(0.0, f64::max);
        outln!(
            "{:<6} {:>10} {:>11.2e} {:>11.2e} {:>11.4} {:>10} {:>10.3}",
            r.method.name().to_uppercase(),
            format!("{reached}/{}", plan.waypoints.len()),
            max_so3,
            max_r3,
            r.max_stroke_deviation_m * 1e3,
            r.iterations,
            r.duration_secs
        )?;
    }
    outln!()
}

/// "1 ink stroke", "2 ink strokes".
fn counted(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// One line of totals per method, and its notes.
pub fn print_totals(reports: &[Printed<'_>]) -> Result<(), Stdout> {
    for p in reports {
        let r = p.report;
        let status = match &r.status {
            RunStatus::Ok => "ok".to_string(),
            RunStatus::Failed(m) => format!("FAILED: {m}"),
        };
        outln!(
            "{}: {status}; max stroke deviation {:.4} mm; drawing time {:.3} s; {}; min |det J_b| {:.3e}; {}; {}",
            r.method.name().to_uppercase(),
            r.max_stroke_deviation_m * 1e3,
            r.duration_secs,
            counted(r.iterations, "iteration"),
            r.min_abs_det_jb,
            counted(p.ink_strokes, "ink stroke"),
            counted(r.safety_violations.len(), "safety violation")
        )?;
        if let Some(c) = &r.contact {
            outln!(
                "  contact: ink covers {:.1}% of the strokes; contact force {:.2}–{:.2} N on them; contact lost over {:.1} mm",
                c.ink_coverage * 100.0,
                c.min_contact_force_n,
                c.max_contact_force_n,
                c.contact_lost_m * 1e3
            )?;
        }
        for m in &r.messages {
            outln!("  note: {m}")?;
        }
    }
    Ok(())
}

/// Board millimetres of board metres.
fn mm(lines: &[Vec<[f64; 2]>]) -> Vec<Vec<[f64; 2]>> {
    lines
        .iter()
        .map(|s| s.iter().map(|p| [p[0] * 1e3, p[1] * 1e3]).collect())
        .collect()
}

/// `drawing.svg`: the planned legs on the board (mm), strokes solid, travel dashed, and the
/// ink (board m), each pen's in its colour (`ink_pens`: each ink line's pen).
pub fn drawing_svg(plan: &Plan, ink: &[Vec<[f64; 2]>], ink_pens: &[usize]) -> String {
    let points: Vec<([f64; 2], bool)> = plan
        .waypoints
        .iter()
        .map(|w| {
            let b = plan.board.to_board(&w.base_from_tcp.origin()).coords;
            ([b.x * 1e3, b.y * 1e3], w.on_board)
        })
        .collect();
    let (strokes, travel) = svg_out::planned_layers(&points);
    let colour_of = |pen: usize| {
        plan.pens
            .iter()
            .find(|span| span.pen == pen)
            .map(|span| span.colour.clone())
    };
    let inks = svg_out::ink_by_pen(&mm(ink), ink_pens, colour_of);
    let mut layers = vec![
        svg_out::Layer::planned(&strokes),
        svg_out::Layer::travel(&travel),
    ];
    layers.extend(inks.iter().map(|(c, l)| svg_out::Layer::ink_of(l, c)));
    svg_out::document("urdraw: ink on the board (board mm, y up)", &layers)
}

/// `paths --svg`: the planned strokes (board m) and the pen-up moves between them, dashed.
pub fn paths_svg(strokes_on_board: &[Vec<[f64; 2]>]) -> String {
    let strokes = mm(strokes_on_board);
    let mut travel = Vec::new();
    for w in strokes.windows(2) {
        if let (Some(a), Some(b)) = (w[0].last(), w[1].first()) {
            travel.push(vec![*a, *b]);
        }
    }
    svg_out::document(
        "urdraw paths: planned strokes (board mm, y up), pen-up moves dashed",
        &[
            svg_out::Layer::planned(&strokes),
            svg_out::Layer::travel(&travel),
        ],
    )
}

/// A run's events to its log, moving a progress bar on the way.
pub struct RunSink {
    /// The run record's writer.
    pub log: RunLog,
    progress: Option<indicatif::ProgressBar>,
    /// The live view's, with `--live`: its STOP cancels the run.
    live: Option<urdraw_live::LiveSink>,
    /// How a pen change ends, and whether to say so on stderr.
    pen_change: (PenChangeWait, bool),
    /// The pen change being held at (its waypoint), once it was announced.
    holding_at: Option<usize>,
    /// Why a hold for Enter stopped the run (standard input ended, or no Enter within
    /// [`MAX_PEN_CHANGE_WAIT_S`]).
    stopped: bool,
    /// `--ros2`: the run's messages.
    #[cfg(feature = "ros2")]
    ros2: Option<std::sync::Arc<Mutex<crate::ros2::Ros2Out>>>,
}

impl RunSink {
    /// A sink writing to `log`, with a progress bar over `waypoints` on a terminal when
    /// `progress`, and the live view's `live`.
    pub fn new(
        log: RunLog,
        progress: bool,
        method: Method,
        waypoints: usize,
        live: Option<urdraw_live::LiveSink>,
    ) -> Self {
        Self {
            log,
            progress: progress.then(|| progress_bar(method, waypoints)).flatten(),
            live,
            pen_change: (PenChangeWait::AtOnce, false),
            holding_at: None,
            stopped: false,
            #[cfg(feature = "ros2")]
            ros2: None,
        }
    }

    /// The states and pens also go to `ros2` (`--ros2`), whose ink starts afresh.
    #[cfg(feature = "ros2")]
    pub fn with_ros2(mut self, ros2: Option<std::sync::Arc<Mutex<crate::ros2::Ros2Out>>>) -> Self {
        if let Some(out) = &ros2 {
            out.lock().unwrap_or_else(PoisonError::into_inner).new_run();
        }
        self.ros2 = ros2;
        self
    }

    /// Pen changes end as `wait` says, announced on stderr when `talk` (a wait for Enter
    /// always is). A wait for Enter needs [`read_enter_presses`] started.
    pub fn with_pen_change(mut self, wait: PenChangeWait, talk: bool) -> Self {
        self.pen_change = (wait, talk);
        self
    }

    /// Clears the bar; returns the log.
    pub fn finish(self) -> RunLog {
        if let Some(bar) = &self.progress {
            bar.finish_and_clear();
        }
        self.log
    }

    /// A line on stderr, above the progress bar.
    fn say(&self, line: &str) {
        match &self.progress {
            Some(bar) => bar.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    }
}

/// What the reader of standard input saw.
enum Input {
    /// A line: Enter.
    Enter,
    /// The end of input (or an error reading it): nothing more can come.
    End,
}

/// The one reader of standard input's lines, for the whole process (a second reader would
/// wait on the first one's lock forever): a press not yet taken is kept, more are dropped.
static ENTER: std::sync::OnceLock<Mutex<Receiver<Input>>> = std::sync::OnceLock::new();
/// Whether standard input has ended (its reader said so once).
static INPUT_ENDED: AtomicBool = AtomicBool::new(false);

/// Starts reading standard input's lines (once; later calls do nothing): from now on an
/// Enter can end a pen change, and one pressed before a change begins is dropped then.
pub fn read_enter_presses() {
    ENTER.get_or_init(|| {
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        std::thread::spawn(move || {
            for line in std::io::stdin().lines() {
                if line.is_err() {
                    break;
                }
                if let Err(TrySendError::Disconnected(_)) = tx.try_send(Input::Enter) {
                    return;
                }
            }
            let _ = tx.send(Input::End);
        });
        Mutex::new(rx)
    });
}

/// Whether Enter was pressed since the last call (`Some(true)`), not (`Some(false)`), or
/// standard input has ended or is not read (`None`).
fn enter_pressed() -> Option<bool> {
    if INPUT_ENDED.load(Ordering::Relaxed) {
        return None;
    }
    let rx = ENTER.get()?.lock().unwrap_or_else(PoisonError::into_inner);
    match rx.try_recv() {
        Ok(Input::Enter) => Some(true),
        Err(TryRecvError::Empty) => Some(false),
        Ok(Input::End) | Err(TryRecvError::Disconnected) => {
            INPUT_ENDED.store(true, Ordering::Relaxed);
            None
        }
    }
}

/// Whether standard input is a terminal this process may read: a terminal, and this
/// process in its foreground (a shell's background job that read it would be stopped by
/// SIGTTIN, mid-run).
pub fn stdin_is_foreground_terminal() -> bool {
    let stdin = std::io::stdin();
    stdin.is_terminal()
        && rustix::termios::tcgetpgrp(&stdin).is_ok_and(|group| group == rustix::process::getpgrp())
}

impl EventSink for RunSink {
    fn event(&mut self, event: &Event<'_>) {
        if let (Some(bar), Event::Waypoint { report, .. }) = (&self.progress, event) {
            bar.inc(1);
            bar.set_message(report.name.clone());
        }
        self.log.event(event);
        if let Some(live) = &mut self.live {
            live.event(event);
        }
        #[cfg(feature = "ros2")]
        if let Some(out) = &self.ros2 {
            let mut out = out.lock().unwrap_or_else(PoisonError::into_inner);
            match event {
                Event::State(state) => out.state(state),
                Event::Pen { span, .. } => out.pen(&span.colour),
                _ => {}
            }
        }
    }

    /// A pen change: announced once, then held for `--pen-change-wait-s`, or until Enter
    /// on a terminal, or not at all on the simulator.
    fn holding(&mut self, span: &urdraw_control::PenSpan, held_secs: f64) -> bool {
        let (wait, talk) = self.pen_change;
        let first = self.holding_at != Some(span.from_waypoint);
        if first {
            self.holding_at = Some(span.from_waypoint);
            let text = span.change_text();
            match wait {
                PenChangeWait::AtOnce if talk => {
                    self.say(&format!("{text} (the simulator goes on at once)"));
                }
                PenChangeWait::Seconds(s) if talk => {
                    self.say(&format!("{text}: going on in {s} s"));
                }
                PenChangeWait::Enter => {
                    // Only what is pressed from now on counts.
                    while enter_pressed() == Some(true) {}
                    self.say(&format!("{text}, then press Enter"));
                }
                _ => {}
            }
        }
        let go_on = match wait {
            PenChangeWait::AtOnce => true,
            // Within a microsecond: the robot's clock is a sum of ticks.
            PenChangeWait::Seconds(s) => held_secs >= s - 1e-6,
            PenChangeWait::Enter => match enter_pressed() {
                Some(pressed) if held_secs <= MAX_PEN_CHANGE_WAIT_S => !first && pressed,
                // The run stops (`cancelled`) rather than draw on with the wrong pen.
                ended => {
                    self.stopped = true;
                    self.say(&if ended.is_none() {
                        "urdraw: standard input ended during the pen change: the run stops there (--resume continues it)".to_string()
                    } else {
                        format!(
                            "urdraw: no Enter within {MAX_PEN_CHANGE_WAIT_S} s of the pen change: the run stops there (--resume continues it)"
                        )
                    });
                    false
                }
            },
        };
        if go_on {
            self.holding_at = None;
        }
        !go_on
    }

    /// STOP on a live view, SIGINT/SIGTERM ([`crate::signals`]), or a pen change that got
    /// no Enter.
    fn cancelled(&self) -> bool {
        self.stopped
            || crate::signals::received().is_some()
            || self
                .live
                .as_ref()
                .is_some_and(urdraw_control::EventSink::cancelled)
    }
}

/// A progress bar on stderr, only on a terminal.
fn progress_bar(method: Method, waypoints: usize) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(waypoints as u64);
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>3} [{bar:40}] {pos}/{len} waypoints, {elapsed} elapsed, {eta} left: {msg}",
    )
    .map(|s| s.progress_chars("=> "))
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(method.name().to_uppercase());
    Some(bar)
}

/// One line a pen: its colour (and layer), strokes, pen-down and pen-up lengths on the board
/// (`paths` and `draw --dry-run`).
pub fn pen_lines(pens: &[urdraw_record::PenRecord]) -> Vec<String> {
    pens.iter()
        .enumerate()
        .map(|(k, pen)| {
            let name = pen.layer.as_ref().map_or(pen.colour.clone(), |l| {
                format!("{} (layer {l})", pen.colour)
            });
            format!(
                "pen {} of {} {name}: {} strokes, {:.4} m down, {:.4} m up",
                k + 1,
                pens.len(),
                pen.strokes,
                pen.pen_down_length_m,
                pen.pen_up_length_m
            )
        })
        .collect()
}
