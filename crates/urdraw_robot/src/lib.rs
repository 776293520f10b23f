//! The robot interface of SPEC §8, and the built-in simulated UR.
//!
//! # Overview
//!
//! - [`RobotBackend`]: what the control code needs from a robot — read the joints, move to
//!   joints in a given duration, switch between free-drive (the pendant) and program control,
//!   stop. The driver in `urdraw_control` is generic over it, so the same code drives the
//!   simulator and a real controller (`urdraw_ur_client::backend::UrBackend`).
//! - [`sim::SimRobot`]: a kinematic UR of any model. It executes each move by linear
//!   interpolation in joint space over its duration, refuses moves that would break a joint
//!   speed or position limit, or change the joints' speed from the previous move's by more
//!   than the hardware's acceleration limit allows over one tick, records its state at
//!   500 Hz of simulated time, and — with a [`contact::Contact`] — computes the pen's contact
//!   force on a surface that need not be where the plan believes (ink where the force is at
//!   least [`contact::INK_FORCE_N`], a protective stop over its limit); without one, ink is
//!   where the pen tip is within 0.5 mm above the [`Board`] or pressed into it.
//! - [`contact`]: the true surface (`--surface`), the pen's spring, the contact force.
//!
//! # Example
//!
//! ```
//! use urdraw_kin::{DhModel, JointVector, model::tool0_from_pen};
//! use urdraw_robot::{RobotBackend, sim::{SimConfig, SimRobot}};
//!
//! let q0 = JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626]);
//! let mut robot = SimRobot::new(DhModel::ur5(), tool0_from_pen(), q0, SimConfig::default())?;
//! let mut q1 = q0;
//! q1[0] += 0.0001;
//! robot.move_joints(&q1, 0.002)?; // 0.05 rad/s from rest in one tick: 25 rad/s², under 40
//! q1[0] += 0.0001;
//! robot.move_joints(&q1, 0.002)?; // the same speed: no acceleration
//! assert!((robot.read_joints()? - q1).norm() < 1e-12);
//! assert_eq!(robot.drain_states().len(), 3); // t = 0, then two ticks at 500 Hz
//! // From rest to 0.5 rad/s in one tick is 250 rad/s²: refused.
//! q1[0] += 0.1;
//! assert!(robot.move_joints(&q1, 0.2).is_err());
//! # Ok::<(), urdraw_robot::sim::SimError>(())
//! ```
//!
//! ## Optional cargo features
//!
//! None.
//!
//! ## Limitations
//!
//! - The simulator is kinematic: no dynamics, no collisions other than the pen's contact with
//!   the surface; its acceleration model is the speed change between consecutive moves. The
//!   contact does not push the arm back: the pen's spring takes the difference.

pub mod contact;
pub mod sim;

use urdraw_kin::{Base, Board as BoardFrame, JointVector, Point, Pose};

/// Who commands the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The program (urdraw) commands the joints.
    Program,
    /// Free-drive / teach mode: the user moves the arm by hand; move commands are refused.
    FreeDrive,
}

/// One recorded robot state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// The robot's clock, seconds since the backend started.
    pub t_secs: f64,
    /// Joint positions, rad.
    pub q: JointVector,
    /// The pen's contact force along the surface normal, N, when the backend models or
    /// measures one (`None` otherwise).
    pub contact_force_n: Option<f64>,
}

/// The robot interface (SPEC §8). Every call either does what it says or returns an error;
/// a refused move leaves the robot where it was.
pub trait RobotBackend {
    /// The backend's error type.
    type Error: std::error::Error + Send + Sync + 'static;

    /// The current joint positions, rad.
    fn read_joints(&mut self) -> Result<JointVector, Self::Error>;

    /// Moves to `q` (rad), arriving after `duration_secs`. Returns when the move is done.
    fn move_joints(&mut self, q: &JointVector, duration_secs: f64) -> Result<(), Self::Error>;

    /// Switches between program control and free-drive.
    fn set_mode(&mut self, mode: Mode) -> Result<(), Self::Error>;

    /// Stops the arm where it is.
    fn stop(&mut self) -> Result<(), Self::Error>;

    /// The robot's clock, seconds.
    fn time_secs(&self) -> f64;

    /// The states recorded since the last call, oldest first (empty for a backend that does
    /// not record).
    fn drain_states(&mut self) -> Vec<RobotState> {
        Vec::new()
    }

    /// Returns once every commanded move has finished (a backend that pipelines moves waits
    /// here; the default, for one that completes each move in `move_joints`, returns at once).
    fn settle(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }

    /// How many commands so far came after the robot had already finished every one before
    /// them: a streaming backend's stream ran dry (the client was late, and the arm paused
    /// or slowed for a tick); 0 for a backend whose moves complete in `move_joints`.
    fn late_commands(&self) -> usize {
        0
    }

    /// Holds still for `duration_secs` (a settle pause).
    fn hold(&mut self, duration_secs: f64) -> Result<(), Self::Error> {
        let q = self.read_joints()?;
        self.move_joints(&q, duration_secs)
    }

    /// A touch-off by the controller's own contact detection (what UR's `tool_contact` and
    /// ur_rtde's `moveUntilContact` do): from where the arm rests, the TCP moves along
    /// `probe.direction_in_base` until the controller detects a contact or the TCP has gone
    /// `probe.depth_m`, then back to where it started. `Some(Ok(Some(q)))`: the joints just
    /// before the contact began; `Some(Ok(None))`: no contact within the depth. `None` (the
    /// default): the backend has no contact detection of its own, and a caller probes tick by
    /// tick from the states' contact force.
    fn probe_contact(
        &mut self,
        probe: &ContactProbe,
    ) -> Option<Result<Option<JointVector>, Self::Error>> {
        let _ = probe;
        None
    }
}

/// A touch-off probe ([`RobotBackend::probe_contact`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactProbe {
    /// The direction the TCP moves, in `base` (a unit vector).
    pub direction_in_base: urdraw_kin::Vec3,
    /// Its speed, m/s.
    pub speed_m_per_s: f64,
    /// Its acceleration, m/s².
    pub accel_m_per_s2: f64,
    /// How far it goes at most, m.
    pub depth_m: f64,
    /// Its speed back to the start, m/s.
    pub retract_m_per_s: f64,
}

/// A drawing board: a plane placed in `base` (origin on the board, z along its normal, away
/// from the board's drawing side, i.e. towards the pen when it is lifted).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// The board frame in `base`.
    pub base_from_board: Pose<Base, BoardFrame>,
}

impl Board {
    /// The horizontal plane `z = height_m` in `base`, board axes along base axes.
    pub fn horizontal(height_m: f64) -> Self {
        Self {
            base_from_board: Pose::from_parts(
                urdraw_kin::Vec3::new(0.0, 0.0, height_m),
                nalgebra::Rotation3::identity(),
            ),
        }
    }

    /// The board's normal (its z axis) in `base`: the side the pen comes from.
    pub fn normal(&self) -> urdraw_kin::Vec3 {
        self.base_from_board
            .rotation_matrix()
            .column(2)
            .into_owned()
    }

    /// A point of `base` in board coordinates (z = height above the board), metres.
    pub fn to_board(&self, p_in_base: &Point<Base>) -> Point<BoardFrame> {
        self.base_from_board.inverse() * *p_in_base
    }
}

/// How close to the board the pen tip must be to leave ink when no contact force is known,
/// m.
pub const DEFAULT_INK_DISTANCE_M: f64 = 0.0005;

/// How far below the board plane a tip still counts as pressing (and inking) when no contact
/// force is known, m: the default spring's travel. Deeper is not a pen on a board.
pub const INK_MAX_DEPTH_M: f64 = 0.005;

/// Whether a tip `height_m` above the board (negative: pressed into it) leaves ink when no
/// contact force is known: within `distance_m` above it, or pressed in by up to
/// [`INK_MAX_DEPTH_M`].
pub fn inks_at_height(height_m: f64, distance_m: f64) -> bool {
    (-INK_MAX_DEPTH_M..=distance_m).contains(&height_m)
}

/// Whether the pen tip leaves ink, pressing with `contact_force_n` when known (at least
/// [`contact::INK_FORCE_N`]), or else by its height over the board ([`inks_at_height`]).
pub fn inks(height_m: f64, contact_force_n: Option<f64>, distance_m: f64) -> bool {
    match contact_force_n {
        Some(f) => f >= contact::INK_FORCE_N,
        None => inks_at_height(height_m, distance_m),
    }
}

/// The ink a pen leaves on a board: the pen tip's successive positions where it presses (by
/// force, or within `distance_m` above the board without one), as polylines in board coordinates (x, y), metres. A new polyline starts each time
/// the pen comes down. Each polyline also has the pen that drew it (a drawing of several
/// pens: [`InkTrace::set_pen`]; 0 otherwise).
#[derive(Clone, Debug)]
pub struct InkTrace {
    board: Board,
    distance_m: f64,
    down: bool,
    lines: Vec<Vec<[f64; 2]>>,
    pen: usize,
    line_pens: Vec<usize>,
}

impl InkTrace {
    /// No ink yet on `board`.
    pub fn new(board: Board, distance_m: f64) -> Self {
        Self {
            board,
            distance_m,
            down: false,
            lines: Vec::new(),
            pen: 0,
            line_pens: Vec::new(),
        }
    }

    /// The pen in the holder from now on: the pen of the lines that begin after this.
    pub fn set_pen(&mut self, pen: usize) {
        self.pen = pen;
    }

    /// The pen tip is now at `pen_in_base`: ink within the trace's distance of the board.
    pub fn add(&mut self, pen_in_base: &Point<Base>) {
        self.add_state(pen_in_base, None);
    }

    /// The pen tip is now at `pen_in_base`, pressing with `contact_force_n` when known: ink
    /// where that force is at least [`contact::INK_FORCE_N`], or, without a force, where
    /// [`inks_at_height`] says so.
    pub fn add_state(&mut self, pen_in_base: &Point<Base>, contact_force_n: Option<f64>) {
        let p = self.board.to_board(pen_in_base).coords;
        let down = inks(p.z, contact_force_n, self.distance_m);
        if down {
            if !self.down {
                self.lines.push(Vec::new());
                self.line_pens.push(self.pen);
            }
            if let Some(line) = self.lines.last_mut() {
                line.push([p.x, p.y]);
            }
        }
        self.down = down;
    }

    /// The polylines so far.
    pub fn lines(&self) -> &[Vec<[f64; 2]>] {
        &self.lines
    }

    /// The polylines, taken.
    pub fn into_lines(self) -> Vec<Vec<[f64; 2]>> {
        self.lines
    }

    /// The polylines and each one's pen, taken.
    pub fn into_lines_and_pens(self) -> (Vec<Vec<[f64; 2]>>, Vec<usize>) {
        (self.lines, self.line_pens)
    }
}
