//! The built-in simulated UR: kinematic, with a simulated clock.

use std::time::{Duration, Instant};

use urdraw_kin::{DhModel, JointVector, Pose, Tcp, Tool0, fk};

use crate::contact::Contact;
use crate::{Board, DEFAULT_INK_DISTANCE_M, InkTrace, Mode, RobotBackend, RobotState};

/// How the simulator behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// The joint speed limit each move is checked against, rad/s (default 1.0 on every joint;
    /// it may not exceed the model's hardware limit, π rad/s on a UR5).
    pub speed_limit_rad_per_s: [f64; 6],
    /// The control period: states are recorded every tick, s (default 0.002, 500 Hz).
    pub tick_secs: f64,
    /// Pace the simulated clock in wall time (`--realtime`); otherwise a run takes as long as
    /// the CPU needs.
    pub realtime: bool,
    /// The drawing board, if any: ink is left where the pen tip is within
    /// `ink_distance_m` of it.
    pub board: Option<Board>,
    /// How close to the board the pen tip must be to leave ink, m (default 0.5 mm), when
    /// there is no `contact`.
    pub ink_distance_m: f64,
    /// The surface the pen really meets and the pen's spring: every state then carries its
    /// contact force, ink is where it is at least [`crate::contact::INK_FORCE_N`], and over
    /// its `max_force_n` the arm makes a protective stop (`None`: no contact is modelled).
    pub contact: Option<Contact>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            speed_limit_rad_per_s: [1.0; 6],
            tick_secs: 0.002,
            realtime: false,
            board: None,
            ink_distance_m: DEFAULT_INK_DISTANCE_M,
            contact: None,
        }
    }
}

/// Why the simulator refused a command.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration that cannot be simulated.
    #[error("simulator configuration: {0}")]
    Config(String),
    /// A target or duration that is NaN or infinite, or a negative duration.
    #[error("move refused: {what} is not a finite, non-negative number ({value})")]
    NotFinite {
        /// What was wrong.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A joint would exceed its speed limit.
    #[error(
        "move refused: joint {joint} would turn at {speed_rad_per_s:.4} rad/s, over its limit {limit_rad_per_s:.4} rad/s"
    )]
    SpeedLimit {
        /// Joint number, 1..=6.
        joint: usize,
        /// The speed the move needs, rad/s.
        speed_rad_per_s: f64,
        /// The limit, rad/s.
        limit_rad_per_s: f64,
    },
    /// A move whose speed differs from the previous move's by more than the hardware's
    /// joint acceleration allows over one control tick.
    #[error(
        "move refused: joint {joint} would accelerate at {accel_rad_per_s2:.1} rad/s², over its hardware limit {limit_rad_per_s2:.1} rad/s²"
    )]
    AccelLimit {
        /// Joint number, 1..=6.
        joint: usize,
        /// The acceleration the move implies, rad/s².
        accel_rad_per_s2: f64,
        /// The model's hardware limit, rad/s².
        limit_rad_per_s2: f64,
    },
    /// A joint target outside its position limits.
    #[error(
        "move refused: joint {joint} target {position_rad:.4} rad is outside [{min_rad:.4}, {max_rad:.4}] rad"
    )]
    PositionLimit {
        /// Joint number, 1..=6.
        joint: usize,
        /// The target, rad.
        position_rad: f64,
        /// Lower limit, rad.
        min_rad: f64,
        /// Upper limit, rad.
        max_rad: f64,
    },
    /// A move while the arm is in free-drive.
    #[error("move refused: the arm is in free-drive")]
    FreeDrive,
    /// The pen pressed harder than the contact's limit: the arm stopped at that tick and
    /// refuses every move after it.
    #[error(
        "protective stop: the pen's contact force reached {force_n:.1} N, over the limit {limit_n:.1} N (at t = {t_secs:.3} s)"
    )]
    ProtectiveStop {
        /// The force at the tick it stopped, N.
        force_n: f64,
        /// The limit, N.
        limit_n: f64,
        /// When, s.
        t_secs: f64,
    },
}

/// A kinematic UR with a simulated clock. See the crate docs.
#[derive(Debug)]
pub struct SimRobot {
    model: DhModel,
    tool0_from_tcp: Pose<Tool0, Tcp>,
    config: SimConfig,
    q: JointVector,
    mode: Mode,
    /// The simulated clock, in whole ticks (so that long runs accumulate no rounding).
    tick: u64,
    /// Time of the last move's end, s (may fall between ticks).
    t_secs: f64,
    /// The joint speeds of the last move, rad/s (zero at rest).
    qd: JointVector,
    states: Vec<RobotState>,
    /// The ink, when there is a board.
    ink: Option<InkTrace>,
    /// The protective stop the arm is in, if any (every move is refused).
    stopped: Option<SimError>,
    wall_start: Instant,
}

impl SimRobot {
    /// A simulated robot standing at `q0` (rad), in program mode, at time 0.
    pub fn new(
        model: DhModel,
        tool0_from_tcp: Pose<Tool0, Tcp>,
        q0: JointVector,
        config: SimConfig,
    ) -> Result<Self, SimError> {
        if !(config.tick_secs.is_finite() && config.tick_secs > 0.0) {
            return Err(SimError::Config(format!(
                "tick {} s must be positive",
                config.tick_secs
            )));
        }
        for (i, (&v, &hw)) in config
            .speed_limit_rad_per_s
            .iter()
            .zip(&model.limits().speed_max_rad_per_s)
            .enumerate()
        {
            if !(v.is_finite() && v > 0.0 && v <= hw + 1e-12) {
                return Err(SimError::Config(format!(
                    "joint {} speed limit {v} rad/s must be in (0, {hw:.4}] rad/s (the {} hardware limit)",
                    i + 1,
                    model.name()
                )));
            }
        }
        if let Some(v) = q0.iter().find(|v| !v.is_finite()) {
            return Err(SimError::NotFinite {
                what: "initial joint",
                value: *v,
            });
        }
        check_position(&model, &q0)?;
        let ink = config
            .board
            .map(|board| InkTrace::new(board, config.ink_distance_m));
        let mut robot = Self {
            model,
            tool0_from_tcp,
            config,
            q: q0,
            mode: Mode::Program,
            tick: 0,
            t_secs: 0.0,
            qd: JointVector::zeros(),
            states: Vec::new(),
            ink,
            stopped: None,
            wall_start: Instant::now(),
        };
        robot.record(0.0, q0);
        if let Some(e) = robot.stopped.take() {
            return Err(SimError::Config(format!(
                "the start configuration already presses the pen too hard: {e}"
            )));
        }
        Ok(robot)
    }

    /// The configuration the simulator checks moves against.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The ink left on the board so far: polylines in board coordinates (x, y), metres.
    pub fn ink(&self) -> &[Vec<[f64; 2]>] {
        self.ink.as_ref().map_or(&[], InkTrace::lines)
    }

    /// The protective stop the arm is in, if any.
    pub fn protective_stop(&self) -> Option<&SimError> {
        self.stopped.as_ref()
    }

    /// The state at `t_secs` recorded: its contact force, its ink; a force over the limit
    /// puts the arm in a protective stop (the caller stops at this tick).
    fn record(&mut self, t_secs: f64, q: JointVector) {
        let contact = self.config.contact;
        let needs_tip = self.ink.is_some() || contact.is_some();
        let tip =
            needs_tip.then(|| fk::base_from_tcp(&self.model, &self.tool0_from_tcp, &q).origin());
        let contact_force_n = match (contact, tip) {
            (Some(c), Some(tip)) => Some(c.force_n(&tip)),
            _ => None,
        };
        self.states.push(RobotState {
            t_secs,
            q,
            contact_force_n,
        });
        if let (Some(ink), Some(tip)) = (&mut self.ink, tip) {
            ink.add_state(&tip, contact_force_n);
        }
        if let (Some(c), Some(f)) = (contact, contact_force_n)
            && f > c.max_force_n
        {
            self.stopped = Some(SimError::ProtectiveStop {
                force_n: f,
                limit_n: c.max_force_n,
                t_secs,
            });
        }
    }
}

fn check_position(model: &DhModel, q: &JointVector) -> Result<(), SimError> {
    let limits = model.limits();
    match limits.first_violation(q) {
        Some((i, v)) => Err(SimError::PositionLimit {
            joint: i + 1,
            position_rad: v,
            min_rad: limits.position_min_rad[i],
            max_rad: limits.position_max_rad[i],
        }),
        None => Ok(()),
    }
}

impl RobotBackend for SimRobot {
    type Error = SimError;

    fn read_joints(&mut self) -> Result<JointVector, SimError> {
        Ok(self.q)
    }

    fn move_joints(&mut self, q: &JointVector, duration_secs: f64) -> Result<(), SimError> {
        if let Some(e) = &self.stopped {
            return Err(e.clone());
        }
        if self.mode == Mode::FreeDrive {
            return Err(SimError::FreeDrive);
        }
        if let Some(v) = q.iter().find(|v| !v.is_finite()) {
            return Err(SimError::NotFinite {
                what: "joint target",
                value: *v,
            });
        }
        if !(duration_secs.is_finite() && duration_secs >= 0.0) {
            return Err(SimError::NotFinite {
                what: "move duration",
                value: duration_secs,
            });
        }
        check_position(&self.model, q)?;
        let dq = q - self.q;
        for i in 0..6 {
            let limit = self.config.speed_limit_rad_per_s[i];
            // A zero-duration move is allowed only when it does not move.
            let speed = if dq[i] == 0.0 {
                0.0
            } else {
                dq[i].abs() / duration_secs
            };
            if speed > limit * (1.0 + 1e-9) {
                return Err(SimError::SpeedLimit {
                    joint: i + 1,
                    speed_rad_per_s: speed,
                    limit_rad_per_s: limit,
                });
            }
        }
        // The arm's speed changes where one move meets the next: over one tick, that change
        // is an acceleration the hardware must be able to give.
        let qd = if duration_secs > 0.0 {
            dq / duration_secs
        } else {
            JointVector::zeros()
        };
        let accel_limit = &self.model.limits().accel_max_rad_per_s2;
        for i in 0..6 {
            let accel = (qd[i] - self.qd[i]).abs() / self.config.tick_secs;
            if accel > accel_limit[i] * (1.0 + 1e-9) {
                return Err(SimError::AccelLimit {
                    joint: i + 1,
                    accel_rad_per_s2: accel,
                    limit_rad_per_s2: accel_limit[i],
                });
            }
        }
        self.qd = qd;
        let (q0, t0) = (self.q, self.t_secs);
        let tick = self.config.tick_secs;
        // Snap to the tick grid when the move ends within a nanosecond of a tick, so that
        // tick-aligned moves accumulate no rounding in the clock.
        let mut t1 = t0 + duration_secs;
        let nearest_tick = (t1 / tick).round() * tick;
        if (nearest_tick - t1).abs() < 1e-9 {
            t1 = nearest_tick;
        }
        // Record every tick that falls in (t0, t1], interpolating linearly in joint space.
        loop {
            let next = self.tick + 1;
            let t = next as f64 * tick;
            if t > t1 + 1e-12 {
                break;
            }
            let s = if duration_secs > 0.0 {
                ((t - t0) / duration_secs).clamp(0.0, 1.0)
            } else {
                1.0
            };
            self.tick = next;
            let q_t = q0 + dq * s;
            self.record(t, q_t);
            if let Some(e) = &self.stopped {
                // Stopped at this tick: the arm stays here, still.
                self.q = q_t;
                self.qd = JointVector::zeros();
                self.t_secs = t;
                return Err(e.clone());
            }
        }
        self.q = *q;
        self.t_secs = t1;
        if self.config.realtime {
            let due = self.wall_start + Duration::from_secs_f64(self.t_secs);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        Ok(())
    }

    fn set_mode(&mut self, mode: Mode) -> Result<(), SimError> {
        self.mode = mode;
        Ok(())
    }

    fn stop(&mut self) -> Result<(), SimError> {
        // Kinematic: moves complete within move_joints, so the arm is already still.
        self.qd = JointVector::zeros();
        Ok(())
    }

    fn time_secs(&self) -> f64 {
        self.t_secs
    }

    fn drain_states(&mut self) -> Vec<RobotState> {
        std::mem::take(&mut self.states)
    }
}
