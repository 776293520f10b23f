//! Motion a real arm can follow (SPEC §10): a plan becomes *moves*, each a geometric path of
//! the pen time-parametrised rest to rest under the working limits, which the controllers
//! track at the control rate.
//!
//! # Moves and paths
//!
//! A plan's legs are grouped into moves: every run of pen-down legs is one **stroke**, every
//! run of pen-up legs (lift, travel above the board, lower — the corners of
//! [`Plan::leg_targets`]) one **travel**. Each move starts and ends at rest; a stroke's
//! internal vertices do not stop it. A vertex whose interior angle is θ is replaced by the
//! circular arc tangent to both legs that passes within the corner tolerance δ of it
//! (GRBL's "junction deviation": radius `r = δ·sin(θ/2)/(1 − sin(θ/2))`, passed at
//! `v = √(a·r)`), shrunk when the legs are too short for it (each leg lends at most half its
//! length to a blend, all of it at a move's end). A reversal (θ = 0) gets no arc: the pen
//! comes to rest there. Pen down δ is `corner_tolerance_m` (0.1 mm by default); in the air,
//! `travel_tolerance_m` (1 mm), at most a quarter of the corner's height above the board.
//! A robot that does not stand at the plan's first waypoint (a calibrated model's pen is a
//! little off the nominal one's) first travels there, rest to rest. Orientation is
//! interpolated (slerp) along each leg by distance; a leg that only turns the pen is a path of
//! its own whose parameter is `ROTATION_LEVER_M` per radian, and the pen stops at both ends of
//! any leg that turns it (the slerp's rate changes there).
//!
//! # Time parametrisation
//!
//! Along a move's path parameter `s` (arc length, m), the motion is `s(t)`, with `x = ṡ²`
//! and `u = s̈`. On a grid along the path (about 1 mm on strokes, 5 mm in the air, every
//! arc subdivided), IK gives the joints on one branch, and the body Jacobian gives
//! `q'(s) = J_b⁻¹·V_b` and `q''(s) = J_b⁻¹·(dV_b/ds − J̇_b·q')` (on both sides of a boundary
//! between pieces, where the curvature jumps). The limits become, at every grid point,
//!
//! - pen speed `|p'|·ṡ ≤ v_tcp`, joint speeds `|q'_j|·ṡ ≤ v_j`;
//! - joint accelerations `|q'_j u + q''_j x| ≤ a_j`;
//! - pen acceleration `|p' u + p'' x| ≤ a_tcp` (`p''` is the curvature on an arc: the
//!   centripetal term counts).
//!
//! The fastest profile under them is found as TOPP-RA does: the maximum velocity curve (the
//! largest `x` at which some `u` is feasible, in closed form), then a backward pass from rest
//! at the end (the most `x` from which the move can still brake in time) and a forward pass
//! from rest at the start (the most acceleration allowed), every step feasible at both its
//! ends. Between grid points `u` is constant. That profile, at the full limits, is the move's
//! time-optimal bound on this grid; the plan is it slowed down in time to `margin` (0.95) of
//! every limit, so that what happens between grid points and between ticks stays inside the
//! limits, and a stroke cruises over its middle `steady_fraction` when that is cheap.
//!
//! The parametrisation is also the preflight of tracked motion: every grid point is reached
//! by IK, is safe, keeps `|det J_b|` over the margin, and no stroke changes IK branch.

//!
//! # Where things are
//!
//! - `path`: a plan's legs grouped into moves, corners blended into arcs, each move a
//!   [`Path`] of pieces;
//! - `sampling`: a move's path on its grid, the joints there by IK, the preflight's checks;
//! - `profile`: the constraints along the grid and the TOPP passes that make a move's
//!   [`Profile`];
//! - this module: the result ([`Trajectory`], its [`Move`]s) and [`Sampler`], which reads it
//!   tick by tick.
//!
//! Joint-space moves ([`crate::joint_move`](mod@crate::joint_move)) are the layer below; this one builds on it and on
//! the preflight's errors ([`crate::preflight`](mod@crate::preflight)).

mod path;
mod profile;
mod sampling;

use urdraw_kin::jacobian::det_body_jacobian;
use urdraw_kin::{Base, JointVector, Pose, Tcp, Vec3};

use crate::controller::StepContext;
use crate::joint_move::MotionLimits;
use crate::options::PathOptions;
use crate::plan::Plan;
use crate::preflight::PreflightError;

pub use path::{Path, PathPoint, ROTATION_LEVER_M};
use profile::{Scaled, Scratch, profile_move};
use sampling::{Sampled, check, sample_moves};

/// A stroke or a travel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MoveKind {
    /// Pen down.
    Stroke,
    /// Pen up.
    Travel,
}

/// Where a waypoint of the plan lies on a move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointMark {
    /// The waypoint's index in the plan.
    pub index: usize,
    /// Its parameter on the move's path, m.
    pub s: f64,
    /// When the move passes it, s from the move's start.
    pub t_secs: f64,
}

/// A move's time parametrisation: `ṡ` at grid points, constant `s̈` between them.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    s: Vec<f64>,
    /// `ṡ` at the grid points, m/s.
    v: Vec<f64>,
    /// The time at each grid point, s.
    t: Vec<f64>,
}

impl Profile {
    /// The move's duration, s.
    pub fn duration_secs(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// `(s, ṡ, s̈)` at time `t` (clamped), starting the search at interval `hint`; returns the
    /// interval found.
    fn at(&self, t: f64, hint: usize) -> ((f64, f64, f64), usize) {
        let n = self.t.len();
        if n < 2 {
            return ((self.s.first().copied().unwrap_or(0.0), 0.0, 0.0), 0);
        }
        let t = t.clamp(0.0, self.duration_secs());
        let mut i = hint.min(n - 2);
        while i + 2 < n && t > self.t[i + 1] {
            i += 1;
        }
        while i > 0 && t < self.t[i] {
            i -= 1;
        }
        let ds = self.s[i + 1] - self.s[i];
        let tau = (t - self.t[i]).max(0.0);
        let span = self.t[i + 1] - self.t[i];
        if ds > 0.0 && self.v[i] == 0.0 && self.v[i + 1] == 0.0 && span > 0.0 {
            // An interval between two stops (integrate gives it the time of a rest-to-rest
            // move): speed up over its first half, brake over its second.
            let a = 4.0 * ds / (span * span);
            let half = span / 2.0;
            return if tau <= half {
                ((self.s[i] + 0.5 * a * tau * tau, a * tau, a), i)
            } else {
                let r = (span - tau).max(0.0);
                ((self.s[i + 1] - 0.5 * a * r * r, a * r, -a), i)
            };
        }
        let accel = if ds > 0.0 {
            (self.v[i + 1].powi(2) - self.v[i].powi(2)) / (2.0 * ds)
        } else {
            0.0
        };
        let v = (self.v[i] + accel * tau).max(0.0);
        let s = (self.s[i] + self.v[i] * tau + 0.5 * accel * tau * tau).min(self.s[i + 1]);
        ((s, v, accel), i)
    }
}

/// One move, parametrised.
#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    /// Stroke or travel.
    pub kind: MoveKind,
    /// The path.
    pub path: Path,
    /// The time parametrisation.
    pub profile: Profile,
    /// The plan's waypoints on this move, in order (its first is where it starts, unless it
    /// is the move after another, whose last waypoint it shares).
    pub waypoints: Vec<WaypointMark>,
    /// The duration under the full limits on the same grid (the time-optimal bound), s.
    pub time_optimal_secs: f64,
    /// The joints at the end, rad.
    pub q_end: JointVector,
}

/// The reference at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Reference {
    /// The pen pose in `base`.
    pub pose: Pose<Base, Tcp>,
    /// The pen's linear velocity in `base`, m/s.
    pub velocity: Vec3,
    /// The pen's angular velocity in `base`, rad/s.
    pub angular_velocity: Vec3,
}

/// Samples a move's reference in time order (keeps its place on the path and the profile).
#[derive(Clone, Debug)]
pub struct Sampler<'a> {
    mv: &'a Move,
    piece: usize,
    interval: usize,
}

impl<'a> Sampler<'a> {
    /// A sampler from the start of `mv`.
    pub fn new(mv: &'a Move) -> Self {
        Self {
            mv,
            piece: 0,
            interval: 0,
        }
    }

    /// The reference at `t` s from the move's start.
    pub fn at(&mut self, t: f64) -> Reference {
        let ((s, v, _), interval) = self.mv.profile.at(t, self.interval);
        self.interval = interval;
        let (p, piece) = self.mv.path.at_hinted(s, self.piece);
        self.piece = piece;
        Reference {
            pose: p.pose,
            velocity: p.tangent * v,
            angular_velocity: p.angular * v,
        }
    }
}

/// Every move of a plan, parametrised, and what the preflight learned on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The moves, in order.
    pub moves: Vec<Move>,
    /// How many grid points were checked.
    pub grid_points: usize,
    /// The smallest `|det J_b|` over them.
    pub min_abs_det_jb: f64,
}

impl Trajectory {
    /// The planned drawing time, s.
    pub fn duration_secs(&self) -> f64 {
        self.moves.iter().map(|m| m.profile.duration_secs()).sum()
    }

    /// The time-optimal bound of the same paths under the full limits, s.
    pub fn time_optimal_secs(&self) -> f64 {
        self.moves.iter().map(|m| m.time_optimal_secs).sum()
    }
}

/// A bundle of sampled moves, numbered by its first.
type Bundle = (usize, Vec<Sampled>);

/// A move checked and profiled, with its smallest `|det J_b|`.
type Checked = Result<(Move, f64), TrajectoryError>;

/// The bundles waiting for a worker: at most `capacity`, taken in order until closed.
struct Bundles {
    state: std::sync::Mutex<(std::collections::VecDeque<Bundle>, bool)>,
    ready: std::sync::Condvar,
    capacity: usize,
}

impl Bundles {
    fn new(capacity: usize) -> Self {
        Self {
            state: std::sync::Mutex::new((std::collections::VecDeque::new(), false)),
            ready: std::sync::Condvar::new(),
            capacity,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, (std::collections::VecDeque<Bundle>, bool)> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Queues `job`, or gives it back when the queue is full.
    fn offer(&self, job: Bundle) -> Result<(), Bundle> {
        let mut state = self.lock();
        if state.0.len() >= self.capacity {
            return Err(job);
        }
        state.0.push_back(job);
        self.ready.notify_one();
        Ok(())
    }

    /// No more bundles will come: the waiting workers are woken to empty the queue and stop.
    fn close(&self) {
        self.lock().1 = true;
        self.ready.notify_all();
    }

    /// The next bundle, waiting for one; `None` once closed and empty.
    fn take(&self) -> Option<Bundle> {
        let mut state = self.lock();
        loop {
            if let Some(job) = state.0.pop_front() {
                return Some(job);
            }
            if state.1 {
                return None;
            }
            state = self
                .ready
                .wait(state)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
    }
}

/// Why a plan cannot be made a trajectory, with the waypoint of the leg where it fails.
pub type TrajectoryError = PreflightError;

/// Parametrises every move of `plan` from `q_start` (rad), checking each grid point as the
/// preflight does: IK on one branch (no branch change with the pen down), `|det J_b|` at
/// least `det_margin`, and every move between grid points passing the safety gate at the
/// joint speed limit.
pub fn plan_trajectory(
    ctx: &StepContext<'_>,
    plan: &Plan,
    q_start: &JointVector,
    limits: &MotionLimits,
    options: &PathOptions,
    det_margin: f64,
) -> Result<Trajectory, TrajectoryError> {
    let mut trajectory = Trajectory {
        moves: Vec::new(),
        grid_points: 0,
        min_abs_det_jb: det_body_jacobian(ctx.model, q_start).abs(),
    };
    crate::preflight::check_budget(
        ctx,
        plan,
        q_start,
        [options.stroke_grid_m, options.travel_grid_m],
        "grid points",
        options.max_grid_points,
    )?;
    let planned = Scaled::new(limits, options.margin);
    let full = Scaled::new(limits, 1.0);
    let here = urdraw_kin::fk::base_from_tcp(ctx.model, ctx.tool0_from_tcp, q_start);
    // The moves are sampled here, in order (each starts where the last one's joints
    // ended), and checked and profiled as they come, in bundles of about `BUNDLE_POINTS`
    // grid points (a dot of a picture is a few dozen: fewer hand-overs), by one worker per
    // other core and by this thread itself whenever the queue is full (and, at the end,
    // until it is empty): one thread per core, each busy until the plan is done.
    const BUNDLE_POINTS: usize = 2048;
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get()) - 1;
    let queue = Bundles::new(2 * workers);
    let profile_bundle = |(first, moves): Bundle, scratch: &mut Scratch| {
        // The preflight's checks of the joints found, then the profile.
        let profiled = moves
            .into_iter()
            .map(|m| {
                let min_abs_det = check(ctx, plan, &m, limits, options, det_margin)?;
                let mv = profile_move(ctx, plan, m, &planned, &full, options, scratch)?;
                Ok((mv, min_abs_det))
            })
            .collect();
        (first, profiled)
    };
    let (done_tx, done_rx) = std::sync::mpsc::channel::<(usize, Vec<Checked>)>();
    let mut sampled_moves = 0usize;
    let mut bundle: Vec<Sampled> = Vec::new();
    let mut bundle_points = 0usize;
    let sampling = std::thread::scope(|scope| {
        for _ in 0..workers {
            let done_tx = done_tx.clone();
            let (queue, profile_bundle) = (&queue, &profile_bundle);
            scope.spawn(move || {
                let mut scratch = Scratch::default();
                while let Some(job) = queue.take() {
                    if done_tx.send(profile_bundle(job, &mut scratch)).is_err() {
                        break;
                    }
                }
            });
        }
        // Hands a bundle on, numbered by its first move, or profiles it here when the
        // queue is full.
        let mut scratch = Scratch::default();
        let mut send = |moves: Vec<Sampled>, scratch: &mut Scratch| {
            let first = sampled_moves;
            sampled_moves += moves.len();
            if let Err(job) = queue.offer((first, moves)) {
                // The receiver lives until the end of this function.
                let _ = done_tx.send(profile_bundle(job, scratch));
            }
        };
        let result = sample_moves(
            ctx,
            plan,
            &here,
            q_start,
            options,
            det_margin,
            &mut trajectory,
            &mut |sampled| {
                bundle_points += sampled.s_grid.len();
                bundle.push(sampled);
                if bundle_points >= BUNDLE_POINTS {
                    bundle_points = 0;
                    send(std::mem::take(&mut bundle), &mut scratch);
                }
                true
            },
        );
        if !bundle.is_empty() {
            send(bundle, &mut scratch);
        }
        queue.close();
        while let Some(job) = queue.take() {
            let _ = done_tx.send(profile_bundle(job, &mut scratch));
        }
        drop(done_tx);
        result
    });
    let mut profiled: Vec<Option<Checked>> = (0..sampled_moves).map(|_| None).collect();
    for (first, results) in done_rx {
        for (i, result) in results.into_iter().enumerate() {
            if let Some(slot) = profiled.get_mut(first + i) {
                *slot = Some(result);
            }
        }
    }
    // The first failure in plan order: a profile's before a later move's sampling.
    for result in profiled {
        match result {
            Some(Ok((mv, min_abs_det))) => {
                trajectory.min_abs_det_jb = trajectory.min_abs_det_jb.min(min_abs_det);
                trajectory.moves.push(mv);
            }
            Some(Err(e)) => return Err(e),
            None => break,
        }
    }
    sampling?;
    Ok(trajectory)
}
