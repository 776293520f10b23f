//! Trajectories handed to the controller whole (`SimServer::follow_trajectory`, what the ROS
//! 2 action's goals become), judged from the controller's own state tick by tick: the arm
//! passes through the points, a program runs meanwhile, a trajectory over the limits is
//! refused with nothing moved, a cancel brings the arm to rest within 100 ms, and a pause,
//! a newer trajectory or a protective stop ends one.

use std::time::{Duration, Instant};

use urdraw_kin::JointVector;
use urdraw_sim_server::controller::{ProgramState, SafetyMode};
use urdraw_sim_server::server::SimServer;
use urdraw_sim_server::trajectory::{
    FollowOutcome, JointTrajectory, TrajectoryError, TrajectoryPoint,
};

use crate::server::{Q0, power_up, serial, server_in_a_large_cell};

/// Every tick's joints from `after` (a tick of the last 0.5 s) while `until` says go on,
/// with whether a program was playing, and the tick: the states the control loop published
/// (`SimServer::states_after`, none missed).
fn record_from(
    s: &SimServer,
    after: u64,
    limit: Duration,
    until: &dyn Fn(&SimServer) -> bool,
) -> Vec<(u64, JointVector, bool)> {
    let mut seen: Vec<(u64, JointVector, bool)> = Vec::new();
    let mut last = after;
    let start = Instant::now();
    while start.elapsed() < limit && until(s) {
        for (tick, st) in s.states_after(last, Duration::from_millis(5)) {
            last = tick;
            seen.push((tick, st.q, st.program == ProgramState::Playing));
        }
    }
    seen
}

/// The arm's largest joint speed in the newest published tick, rad/s (the live state's is
/// zero between a tick's start and its program's step).
fn published_speed(s: &SimServer) -> f64 {
    let now = s.with_state(|st| st.ticks);
    s.states_after(now.saturating_sub(3), Duration::from_millis(5))
        .last()
        .map_or(0.0, |(_, st)| st.qd.amax())
}

/// [`record_from`] now.
fn record(
    s: &SimServer,
    limit: Duration,
    until: &dyn Fn(&SimServer) -> bool,
) -> Vec<(u64, JointVector, bool)> {
    record_from(s, s.with_state(|st| st.ticks), limit, until)
}

/// The distance from `p` to the polyline through `path`, rad (largest joint, along the
/// nearest segment).
fn distance_to_path(p: &JointVector, path: &[JointVector]) -> f64 {
    path.windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let f = if d.norm_squared() > 0.0 {
                ((p - w[0]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (w[0] + d * f)).amax()
        })
        .fold(f64::INFINITY, f64::min)
}

fn five_points() -> JointTrajectory {
    let q0 = JointVector::from(Q0);
    let offsets = [0.1, 0.25, 0.15, -0.05, 0.2];
    let speeds = [0.3, 0.1, -0.2, 0.1, 0.0];
    JointTrajectory {
        points: (0..5)
            .map(|i| TrajectoryPoint {
                time_from_start_secs: 0.5 * (i + 1) as f64,
                positions: q0 + JointVector::from([1.0, -0.5, 0.8, 0.3, 0.6, -1.0]) * offsets[i],
                velocities: Some(JointVector::from([1.0, -0.5, 0.8, 0.3, 0.6, -1.0]) * speeds[i]),
                accelerations: None,
            })
            .collect(),
    }
}

#[test]
fn a_trajectory_of_five_points_is_followed_through_each_as_a_running_program() {
    let _serial = serial();
    let s = server_in_a_large_cell(Q0);
    // Powered off: refused, saying so.
    let refused = s.follow_trajectory(&five_points()).unwrap_err();
    assert!(refused.to_string().contains("not running"), "{refused}");
    power_up(&s);
    // Some ticks at rest first, to record the start from.
    std::thread::sleep(Duration::from_millis(50));
    let traj = five_points();
    // From a published tick before it, at rest.
    let before = s.with_state(|st| st.ticks).saturating_sub(2);
    let following = s.follow_trajectory(&traj).unwrap();
    let states = record_from(&s, before, Duration::from_secs(6), &|_| {
        following.outcome().is_none()
    });
    assert_eq!(following.outcome(), Some(FollowOutcome::Succeeded));
    let path: Vec<JointVector> = states.iter().map(|x| x.1).collect();
    for (i, p) in traj.points.iter().enumerate() {
        let off = distance_to_path(&p.positions, &path);
        eprintln!("point {i}: {off:.2e} rad from the arm's path");
        assert!(off <= 1e-3, "point {i} is {off} rad from the arm's path");
    }
    // The arm stepped in 1,250 ticks (2.5 s), one after the other, each with a program
    // running (the last: it ends in the tick of its last step).
    let moving: Vec<_> = states
        .windows(2)
        .filter(|w| w[1].1 != w[0].1)
        .map(|w| w[1])
        .collect();
    let without: Vec<usize> = (0..moving.len()).filter(|&i| !moving[i].2).collect();
    assert!(
        without.is_empty() || without == [moving.len() - 1],
        "ticks without a program: {without:?} of {}",
        moving.len()
    );
    let ticks = moving.last().unwrap().0 - moving[0].0 + 1;
    assert_eq!((ticks, moving.len()), (1250, 1250));
    let end = s.state().q;
    assert!((end - traj.points[4].positions).amax() < 1e-12, "{end}");
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(s.state().program, ProgramState::Stopped);
    assert_eq!(s.state().safety_mode, SafetyMode::Normal);
    // Back to the start at the speed slider's 50%: twice the ticks.
    s.with_state(|st| st.speed_slider = 0.5);
    let back = JointTrajectory {
        points: vec![TrajectoryPoint {
            time_from_start_secs: 1.0,
            positions: JointVector::from(Q0),
            velocities: Some(JointVector::zeros()),
            accelerations: None,
        }],
    };
    // From a published tick before it, at rest.
    let before = s.with_state(|st| st.ticks).saturating_sub(2);
    let following = s.follow_trajectory(&back).unwrap();
    let states = record_from(&s, before, Duration::from_secs(4), &|_| {
        following.outcome().is_none()
    });
    assert_eq!(following.outcome(), Some(FollowOutcome::Succeeded));
    let moving: Vec<_> = states
        .windows(2)
        .filter(|w| w[1].1 != w[0].1)
        .map(|w| w[1])
        .collect();
    let ticks = moving.last().unwrap().0 - moving[0].0 + 1;
    assert_eq!((ticks, moving.len()), (1000, 1000), "at 50%");
    assert_eq!(s.state().q, JointVector::from(Q0));
    s.shutdown();
}

#[test]
fn a_trajectory_over_the_limits_is_refused_whole_and_nothing_moves() {
    let _serial = serial();
    let s = server_in_a_large_cell(Q0);
    power_up(&s);
    let q0 = JointVector::from(Q0);
    let point = |t: f64, dq: f64| TrajectoryPoint {
        time_from_start_secs: t,
        positions: q0 + JointVector::from([dq, 0.0, 0.0, 0.0, 0.0, 0.0]),
        velocities: Some(JointVector::zeros()),
        accelerations: None,
    };
    // 2.5 rad in 1 s, cubic: 3.75 rad/s at its fastest, over a UR5's 3.15 (at 15 rad/s²).
    let fast = JointTrajectory {
        points: vec![point(1.0, 2.5)],
    };
    // 1 rad in 0.2 s: 150 rad/s² at the start.
    let sudden = JointTrajectory {
        points: vec![point(0.2, 1.0)],
    };
    // Ends moving: a stop at once.
    let mut moving = point(1.0, 0.1);
    moving.velocities = Some(JointVector::from([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]));
    for (traj, says) in [
        (fast, "would turn at"),
        (sudden, "over its hardware limit"),
        (
            JointTrajectory {
                points: vec![moving],
            },
            "accelerate",
        ),
        (
            JointTrajectory {
                points: vec![point(4.0, 6.5)],
            },
            "outside its limits",
        ),
    ] {
        let e = s.follow_trajectory(&traj).unwrap_err();
        assert!(matches!(e, TrajectoryError::Limit { .. }), "{e}");
        assert!(e.to_string().contains(says), "{e}");
    }
    std::thread::sleep(Duration::from_millis(30));
    let st = s.state();
    assert_eq!(st.q, q0);
    assert_eq!(st.program, ProgramState::Stopped);
    assert_eq!(st.safety_mode, SafetyMode::Normal);
    s.shutdown();
}

#[test]
fn a_cancel_brings_the_arm_to_rest_within_100_ms_and_a_new_trajectory_preempts_the_old() {
    let _serial = serial();
    let s = server_in_a_large_cell(Q0);
    power_up(&s);
    let q0 = JointVector::from(Q0);
    // 2 rad of joint 1 in 2 s, cubic from rest to rest: 1.5 rad/s at the middle.
    let long = JointTrajectory {
        points: vec![TrajectoryPoint {
            time_from_start_secs: 2.0,
            positions: q0 + JointVector::from([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            velocities: Some(JointVector::zeros()),
            accelerations: None,
        }],
    };
    let following = s.follow_trajectory(&long).unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let speed_then = published_speed(&s);
    assert!(speed_then > 1.0, "{speed_then}");
    let (asked_tick, asked) = (s.state().ticks, Instant::now());
    following.cancel();
    let states = record_from(&s, asked_tick - 1, Duration::from_secs(1), &|s| {
        published_speed(s) > 0.0
    });
    let took = asked.elapsed();
    // The first tick the arm did not move in.
    let rest_tick = states
        .windows(2)
        .find(|w| w[1].1 == w[0].1)
        .map_or(u64::MAX, |w| w[1].0);
    let ticks = rest_tick.saturating_sub(asked_tick);
    eprintln!(
        "cancel at {speed_then:.2} rad/s: at rest {ticks} ticks later ({took:?} of the host)"
    );
    // 1.5 rad/s at 38 rad/s²: 40 ms.
    assert!(ticks <= 50, "{ticks} ticks");
    assert!(took < Duration::from_millis(100), "{took:?}");
    let deadline = Instant::now() + Duration::from_secs(1);
    while following.outcome().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(following.outcome(), Some(FollowOutcome::Canceled));
    assert_eq!(s.state().safety_mode, SafetyMode::Normal);
    // A new one while another moves: the old is cancelled, the new starts from rest.
    let at = s.state().q;
    let back = JointTrajectory {
        points: vec![TrajectoryPoint {
            time_from_start_secs: 3.0,
            positions: q0,
            velocities: Some(JointVector::zeros()),
            accelerations: None,
        }],
    };
    let first = s.follow_trajectory(&back).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let second = s.follow_trajectory(&back).unwrap();
    assert_eq!(first.outcome(), Some(FollowOutcome::Canceled));
    record(&s, Duration::from_secs(5), &|_| second.outcome().is_none());
    assert_eq!(second.outcome(), Some(FollowOutcome::Succeeded));
    assert!((s.state().q - q0).amax() < 1e-12 && at != q0);
    assert_eq!(s.state().safety_mode, SafetyMode::Normal);
    // A malformed goal does not stop the one that runs; a pause brings it to rest and ends it.
    let following = s.follow_trajectory(&long).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let malformed = s
        .follow_trajectory(&JointTrajectory::default())
        .unwrap_err();
    assert_eq!(malformed, TrajectoryError::Empty);
    assert_eq!(following.outcome(), None);
    assert!(published_speed(&s) > 0.5);
    assert!(s.dashboard("pause").starts_with("Pausing"), "pause");
    record(&s, Duration::from_secs(1), &|_| {
        following.outcome().is_none()
    });
    assert_eq!(
        following.outcome(),
        Some(FollowOutcome::Aborted(
            "the program was paused: the arm was brought to rest".into()
        ))
    );
    assert_eq!(published_speed(&s), 0.0);
    assert_eq!(s.state().safety_mode, SafetyMode::Normal);
    std::thread::sleep(Duration::from_millis(50));
    // A protective stop on the way ends it, saying so.
    let following = s.follow_trajectory(&long).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    s.with_state(|st| st.safety_mode = SafetyMode::ProtectiveStop);
    record(&s, Duration::from_secs(1), &|_| {
        following.outcome().is_none()
    });
    assert_eq!(
        following.outcome(),
        Some(FollowOutcome::Aborted(
            "the robot is in PROTECTIVE_STOP".into()
        ))
    );
    s.shutdown();
}
