//! The simulated robot's contract: limits refused, states at 500 Hz, ink on the board, the
//! pen's contact.
#![allow(clippy::unwrap_used, clippy::approx_constant)]

mod contact;

use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, fk};
use urdraw_robot::sim::{SimConfig, SimError, SimRobot};
use urdraw_robot::{Board, Mode, RobotBackend};

fn start() -> JointVector {
    JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626])
}

fn robot(config: SimConfig) -> SimRobot {
    SimRobot::new(DhModel::ur5(), tool0_from_pen(), start(), config).unwrap()
}

/// From `from` to `to` in `secs`, one command per 2 ms tick along a cosine ramp (rest to
/// rest, peak acceleration `π²/2 · Δq / secs²`).
fn ramp(r: &mut SimRobot, from: &JointVector, to: &JointVector, secs: f64) {
    let ticks = (secs / 0.002).round() as usize;
    for k in 1..=ticks {
        let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / ticks as f64).cos();
        r.move_joints(&(from + (to - from) * s), 0.002).unwrap();
    }
}

#[test]
fn moves_interpolate_linearly_and_record_every_tick() {
    let mut r = robot(SimConfig::default());
    let mut q1 = start();
    // 0.025 and 0.05 rad/s from rest: 12.5 and 25 rad/s² over the first tick, under the
    // UR5's 40.
    q1[1] += 0.005;
    q1[5] -= 0.01;
    r.move_joints(&q1, 0.2).unwrap();
    let states = r.drain_states();
    assert_eq!(states.len(), 101);
    for (k, s) in states.iter().enumerate() {
        assert!((s.t_secs - k as f64 * 0.002).abs() < 1e-12);
        let expected = start() + (q1 - start()) * (k as f64 / 100.0);
        assert!((s.q - expected).norm() < 1e-12, "tick {k}");
    }
    assert!((r.time_secs() - 0.2).abs() < 1e-15);
    assert!(r.drain_states().is_empty());
}

#[test]
fn a_speed_change_beyond_the_hardware_acceleration_is_refused() {
    let mut r = robot(SimConfig::default());
    // From rest to 0.1 rad/s in one 2 ms tick: 50 rad/s², over the UR5's 40.
    let mut q1 = start();
    q1[2] += 0.0002;
    let err = r.move_joints(&q1, 0.002).unwrap_err();
    assert_eq!(
        err.to_string(),
        "move refused: joint 3 would accelerate at 50.0 rad/s², over its hardware limit 40.0 rad/s²"
    );
    assert!(matches!(err, SimError::AccelLimit { joint: 3, .. }));
    assert_eq!(r.read_joints().unwrap(), start(), "nothing moved");
    // 0.07 rad/s (35 rad/s²) is allowed, and so is stopping from it in one tick; turning
    // back at once (70 rad/s²) is not.
    q1[2] = start()[2] + 0.00014;
    r.move_joints(&q1, 0.002).unwrap();
    let err = r.move_joints(&start(), 0.002).unwrap_err();
    assert!(
        matches!(err, SimError::AccelLimit { joint: 3, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("70.0 rad/s²"), "{err}");
    r.move_joints(&q1, 0.002).unwrap();
    // A stop brings the model to rest: starting again from rest is allowed.
    r.stop().unwrap();
    let mut q2 = q1;
    q2[2] += 0.00014;
    r.move_joints(&q2, 0.002).unwrap();
    // A cosine ramp of 0.5 rad in 0.8 s (peak 3.9 rad/s²) passes.
    let mut r = robot(SimConfig::default());
    let mut far = start();
    far[0] += 0.5;
    ramp(&mut r, &start(), &far, 0.8);
    assert!((r.read_joints().unwrap() - far).amax() < 1e-12);
}

#[test]
fn limits_and_free_drive_refuse_the_move_and_leave_the_arm() {
    let mut r = robot(SimConfig::default());
    let mut fast = start();
    fast[2] += 0.5;
    let err = r.move_joints(&fast, 0.25).unwrap_err();
    assert!(
        matches!(err, SimError::SpeedLimit { joint: 3, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("2.0000 rad/s"), "{err}");
    let mut far = start();
    far[0] = 7.0;
    assert!(matches!(
        r.move_joints(&far, 100.0).unwrap_err(),
        SimError::PositionLimit { joint: 1, .. }
    ));
    let mut nan = start();
    nan[4] = f64::NAN;
    assert!(r.move_joints(&nan, 1.0).is_err());
    r.set_mode(Mode::FreeDrive).unwrap();
    assert_eq!(
        r.move_joints(&start(), 1.0).unwrap_err(),
        SimError::FreeDrive
    );
    r.set_mode(Mode::Program).unwrap();
    assert_eq!(r.read_joints().unwrap(), start());
    assert_eq!(r.time_secs(), 0.0);
    // A speed limit above the hardware's is a configuration error.
    let config = SimConfig {
        speed_limit_rad_per_s: [4.0; 6],
        ..SimConfig::default()
    };
    assert!(SimRobot::new(DhModel::ur5(), tool0_from_pen(), start(), config).is_err());
}

#[test]
fn ink_is_left_only_near_the_board() {
    let ur5 = DhModel::ur5();
    let pen_z = fk::base_from_tcp(&ur5, &tool0_from_pen(), &start())
        .translation()
        .z;
    let config = SimConfig {
        board: Some(Board::horizontal(pen_z)),
        ..SimConfig::default()
    };
    let mut r = robot(config);
    // Along the board: joint 1 sweeps the pen at constant height.
    let mut q1 = start();
    q1[0] += 0.1;
    ramp(&mut r, &start(), &q1, 0.2);
    // Lift: joint 2 raises the pen well above 0.5 mm.
    let mut q2 = q1;
    q2[1] -= 0.05;
    ramp(&mut r, &q1, &q2, 0.1);
    let ink = r.ink();
    assert_eq!(ink.len(), 1, "one stroke");
    assert!(ink[0].len() > 100);
    let first = ink[0][0];
    let p0 = fk::base_from_tcp(&ur5, &tool0_from_pen(), &start()).translation();
    assert!((first[0] - p0.x).abs() < 1e-12 && (first[1] - p0.y).abs() < 1e-12);
}

#[test]
fn ink_trace_starts_a_line_each_time_the_pen_comes_down() {
    use urdraw_kin::{Base, Point};
    use urdraw_robot::{DEFAULT_INK_DISTANCE_M, InkTrace};
    // A board 0.1 m up; the pen at heights 0.1004 (on), 0.1 (on), 0.12 (off), 0.0996 (on).
    let mut trace = InkTrace::new(Board::horizontal(0.1), DEFAULT_INK_DISTANCE_M);
    for (x, z) in [(0.0, 0.1004), (0.01, 0.1), (0.02, 0.12), (0.03, 0.0996)] {
        trace.add(&Point::<Base>::xyz(x, 0.5, z));
    }
    let lines = trace.into_lines();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert_eq!(lines[0].len(), 2);
    assert!((lines[0][1][0] - 0.01).abs() < 1e-12 && (lines[0][1][1] - 0.5).abs() < 1e-12);
    assert_eq!(lines[1].len(), 1);
    assert!((lines[1][0][0] - 0.03).abs() < 1e-12);
}
