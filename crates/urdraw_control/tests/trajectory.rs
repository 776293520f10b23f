//! The trajectory layer: blended paths under the working limits, checked tick by tick from
//! IK of the sampled reference (an independent measure of what the planner promises).

use rand::{Rng, SeedableRng};
use urdraw_control::PreflightReason;
use urdraw_control::controller::StepContext;
use urdraw_control::plan::{self, Placement};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_control::trajectory::{self, MoveKind, Sampler, Trajectory};
use urdraw_control::{MotionLimits, PathOptions};
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, Vec3, fk, ik};

const TICK: f64 = 0.002;

/// What the ticks of a trajectory measure: the largest joint speed and acceleration, pen
/// speed and acceleration (finite differences of 2 ms samples: joints by IK of the reference,
/// nearest to the last), and the pen's largest distance from its stroke polylines.
#[derive(Debug, Default)]
struct Measured {
    joint_speed: f64,
    joint_accel: f64,
    pen_speed: f64,
    pen_accel: f64,
    deviation_m: f64,
    end_speed: f64,
}

fn distance_to_polyline(p: &Vec3, polyline: &[Vec3]) -> f64 {
    polyline
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let t = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a + ab * t - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

fn measure(
    model: &DhModel,
    traj: &Trajectory,
    q0: &JointVector,
    strokes: &[Vec<Vec3>],
) -> Measured {
    let pen = tool0_from_pen();
    let mut m = Measured::default();
    let mut q = *q0;
    let mut qs = vec![*q0, *q0];
    let p0 = fk::base_from_tcp(model, &pen, q0).translation();
    let mut ps = vec![p0, p0];
    let mut stroke = 0;
    for mv in &traj.moves {
        let mut sampler = Sampler::new(mv);
        let ticks = (mv.profile.duration_secs() / TICK).round() as usize;
        for k in 1..=ticks {
            let r = sampler.at(k as f64 * TICK);
            let solutions = ik::ik_tcp(model, &pen, &r.pose, &q);
            q = ik::select_nearest(&solutions, &q, model.limits(), |_| true)
                .unwrap()
                .0;
            let p = r.pose.translation();
            if mv.kind == MoveKind::Stroke {
                m.deviation_m = m
                    .deviation_m
                    .max(distance_to_polyline(&p, &strokes[stroke]));
            }
            qs.push(q);
            ps.push(p);
            let n = qs.len();
            m.joint_speed = m.joint_speed.max(((qs[n - 1] - qs[n - 2]) / TICK).amax());
            m.joint_accel = m
                .joint_accel
                .max(((qs[n - 1] - qs[n - 2] * 2.0 + qs[n - 3]) / (TICK * TICK)).amax());
            m.pen_speed = m.pen_speed.max((ps[n - 1] - ps[n - 2]).norm() / TICK);
            m.pen_accel = m
                .pen_accel
                .max((ps[n - 1] - ps[n - 2] * 2.0 + ps[n - 3]).norm() / (TICK * TICK));
        }
        m.end_speed = m
            .end_speed
            .max(sampler.at(mv.profile.duration_secs()).velocity.norm());
        if mv.kind == MoveKind::Stroke {
            stroke += 1;
        }
    }
    m
}

fn placement(model: &DhModel) -> Placement {
    let pen = tool0_from_pen();
    let at = |q: &JointVector| fk::base_from_tcp(model, &pen, q).translation();
    let board = plan::board_from_points(
        &at(&task_t::default_start_joints()),
        &at(&task_t::default_end_joints()),
        None,
    )
    .unwrap();
    Placement {
        board,
        pen_rotation: plan::pen_down_rotation(&board),
        pen_up_m: 0.02,
        height_map: None,
    }
}

/// Seeded random polylines on the default board: sharp and shallow corners, repeated points,
/// turns back on themselves, segments from 0.1 mm to 40 mm.
fn random_strokes(seed: u64, count: usize) -> Vec<Vec<[f64; 2]>> {
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let mut p = [rng.random_range(0.02..0.1), rng.random_range(0.02..0.1)];
            let mut stroke = vec![p];
            let mut heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            for _ in 0..rng.random_range(2..12) {
                match rng.random_range(0..10) {
                    0 => {}                               // a repeated point
                    1 => heading += std::f64::consts::PI, // back on itself
                    _ => heading += rng.random_range(-2.8..2.8),
                }
                let length = 10f64.powf(rng.random_range(-4.0..-1.4));
                p = [
                    (p[0] + length * heading.cos()).clamp(0.0, 0.12),
                    (p[1] + length * heading.sin()).clamp(0.0, 0.12),
                ];
                stroke.push(p);
            }
            stroke
        })
        .collect()
}

#[test]
fn random_polylines_are_followed_within_every_limit_and_the_corner_tolerance() {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let placement = placement(&model);
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    let limits = MotionLimits::default();
    let options = PathOptions::default();
    for seed in 0..4 {
        let strokes = random_strokes(seed, 12);
        let plan = plan::from_strokes(&placement, &strokes, &start);
        let traj = trajectory::plan_trajectory(&ctx, &plan, &q0, &limits, &options, 1e-4)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let polylines: Vec<Vec<Vec3>> = strokes
            .iter()
            .map(|s| {
                s.iter()
                    .map(|xy| placement.pose_at(*xy, 0.0).translation())
                    .collect()
            })
            .collect();
        let m = measure(&model, &traj, &q0, &polylines);
        // The limits hold at every tick (the planner works at 95% of them).
        assert!(m.joint_speed <= 1.0, "seed {seed}: {m:?}");
        assert!(m.joint_accel <= 1.4, "seed {seed}: {m:?}");
        assert!(m.pen_speed <= 0.25, "seed {seed}: {m:?}");
        assert!(m.pen_accel <= 1.2, "seed {seed}: {m:?}");
        // Pen down, the path stays within the corner tolerance of the polyline.
        assert!(
            m.deviation_m <= options.corner_tolerance_m + 1e-9,
            "seed {seed}: {m:?}"
        );
        // Every move ends at rest.
        assert!(m.end_speed < 1e-9, "seed {seed}: {m:?}");
        // The planned time is the bound on its own grid, stretched to whole ticks, for the
        // 5% margin and for a steady stroke at most.
        for mv in &traj.moves {
            let (planned, optimal) = (mv.profile.duration_secs(), mv.time_optimal_secs);
            let most = match mv.kind {
                MoveKind::Stroke => options.steady_cost * optimal,
                MoveKind::Travel => optimal / 0.95,
            };
            assert!(
                optimal <= planned + 1e-12 && planned <= most + TICK,
                "seed {seed}: {planned} vs {optimal}"
            );
        }
    }
}

#[test]
fn a_straight_stroke_is_drawn_at_a_steady_speed_near_its_time_optimal_duration() {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let placement = placement(&model);
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    // 100 mm along the board.
    let plan = plan::from_strokes(&placement, &[vec![[0.0, 0.02], [0.1, 0.02]]], &start);
    let limits = MotionLimits::default();
    let traj =
        trajectory::plan_trajectory(&ctx, &plan, &q0, &limits, &PathOptions::default(), 1e-4)
            .unwrap();
    let stroke = traj
        .moves
        .iter()
        .find(|m| m.kind == MoveKind::Stroke)
        .unwrap();
    let mut sampler = Sampler::new(stroke);
    let duration = stroke.profile.duration_secs();
    let samples: Vec<(Vec3, f64)> = (0..=2000)
        .map(|k| {
            let r = sampler.at(duration * k as f64 / 2000.0);
            (r.pose.translation(), r.velocity.norm())
        })
        .collect();
    let peak = samples.iter().map(|s| s.1).fold(0.0, f64::max);
    // Rest to rest, no faster than the pen's own trapezoid (t = L/v + v/a) allows.
    let (v, a) = (0.95 * 0.25, 0.95 * 1.2);
    assert!(peak <= v + 1e-9, "{peak}");
    assert!(duration >= 0.1 / v + v / a, "{duration}");
    // Steady over the middle 60% of its length: the speed's spread under 5% of its mean (here
    // the joint accelerations bind, so the fastest profile would still be speeding up).
    let start = samples[0].0;
    let middle: Vec<f64> = samples
        .iter()
        .filter(|(p, _)| (0.02..=0.08).contains(&(p - start).norm()))
        .map(|s| s.1)
        .collect();
    let mean = middle.iter().sum::<f64>() / middle.len() as f64;
    let std = (middle.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / middle.len() as f64).sqrt();
    assert!(std <= 0.05 * mean, "{std} vs {mean}");
    assert!(
        duration <= 1.14 * stroke.time_optimal_secs + 0.002,
        "{duration}"
    );
}

#[test]
fn a_resumed_travel_that_turns_the_pen_slightly_moves_smoothly() {
    // A resumed run (network test, 2026-12-15) starts where the arm stopped, its orientation
    // µrad off the drawing's: the travel's segments turn the pen (each a stop at its ends),
    // and joint 1, which hardly moves on the way down (q' ~ 1e-10), once made the closed-form
    // acceleration bound cancel to zero over a whole segment, whose points then jumped by
    // 4.3 mm between two ticks.
    use urdraw_control::plan::{Plan, Waypoint};
    use urdraw_kin::{Pose, Vec3};
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let q0 = JointVector::from([
        2.9778953662,
        -1.0942339912,
        1.6143197826,
        1.0507149441,
        1.5707990743,
        -1.7345046338,
    ]);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        -0.9999999999277761,
        -1.1019626834918306e-05,
        -4.797469868638191e-06,
        -1.1019617277119309e-05,
        0.9999999999372994,
        -1.992273656360801e-06,
        4.7974918224496335e-06,
        -1.99222078993506e-06,
        -0.9999999999865075,
    ));
    let here = fk::base_from_tcp(&model, &pen, &q0);
    let board = urdraw_robot::Board {
        base_from_board: Pose::from_parts(
            Vec3::new(0.0, 0.0, 0.04997564076276735),
            nalgebra::Rotation3::identity(),
        ),
    };
    let waypoints = vec![
        Waypoint {
            name: "resume".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.4525904357053497,
                    -0.013128306600203872,
                    0.06729435417369625,
                ),
                *here.rotation(),
            ),
            on_board: false,
        },
        Waypoint {
            name: "resume lift".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.4525904357053497,
                    -0.013128306600203872,
                    0.08729435417369626,
                ),
                *here.rotation(),
            ),
            on_board: false,
        },
        Waypoint {
            name: "middle_up".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.44562860330899756,
                    -0.06263211490438626,
                    0.06998904725180106,
                ),
                rot,
            ),
            on_board: false,
        },
        Waypoint {
            name: "middle".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.44562860330899756,
                    -0.06263211490438626,
                    0.04998904725180106,
                ),
                rot,
            ),
            on_board: true,
        },
        Waypoint {
            name: "vertical_end".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.34661727091239425,
                    -0.04870818706274468,
                    0.04998607066931606,
                ),
                rot,
            ),
            on_board: true,
        },
        Waypoint {
            name: "vertical_end_up".into(),
            base_from_tcp: Pose::from_parts(
                Vec3::new(
                    0.34661727091239425,
                    -0.04870818706274468,
                    0.06998607066931606,
                ),
                rot,
            ),
            on_board: false,
        },
    ];
    let plan = Plan {
        waypoints,
        board,
        pens: Vec::new(),
    };
    let traj = trajectory::plan_trajectory(
        &ctx,
        &plan,
        &q0,
        &MotionLimits::default(),
        &PathOptions::default(),
        1e-4,
    )
    .unwrap();
    let mut worst_step: f64 = 0.0;
    for mv in &traj.moves {
        let mut sampler = Sampler::new(mv);
        let n = (mv.profile.duration_secs() / TICK).round() as usize;
        let mut last = sampler.at(0.0).pose.translation();
        for k in 1..=n {
            let p = sampler.at(k as f64 * TICK).pose.translation();
            worst_step = worst_step.max((p - last).norm());
            last = p;
        }
    }
    // At most 0.25 m/s over a 2 ms tick.
    assert!(worst_step <= 0.25 * TICK + 1e-9, "{worst_step}");
    let m = measure(
        &model,
        &traj,
        &q0,
        &[vec![
            plan.waypoints[3].base_from_tcp.translation(),
            plan.waypoints[4].base_from_tcp.translation(),
        ]],
    );
    assert!(m.joint_accel <= 1.4 && m.pen_accel <= 1.2, "{m:?}");
}

#[test]
fn trapezoids_reach_their_end_at_their_duration() {
    let t = urdraw_control::Trapezoid::new(1.0, 1.05, 1.4, 0.0);
    assert!((t.duration_secs - (1.0 / 1.05 + 1.05 / 1.4)).abs() < 1e-12);
    assert!((t.fraction_at(t.duration_secs) - 1.0).abs() < 1e-12);
    assert!(t.fraction_at(0.0) == 0.0);
    // A short move never reaches v: a triangle.
    let t = urdraw_control::Trapezoid::new(0.1, 1.05, 1.4, 0.0);
    assert!((t.duration_secs - 2.0 * (0.1f64 / 1.4).sqrt()).abs() < 1e-12);
    // With t given, the move takes t.
    let t = urdraw_control::Trapezoid::new(0.5, 1.05, 1.4, 2.0);
    assert!((t.duration_secs - 2.0).abs() < 1e-12);
    assert!((t.fraction_at(1.0) - 0.5).abs() < 1e-12);
    let t = urdraw_control::Trapezoid::new(0.5, 1.05, 1.4, 0.05);
    assert!((t.fraction_at(0.05) - 1.0).abs() < 1e-12);
}

/// A trajectory refused near a singularity names the singularity margin it was given (it
/// named the 95% limit margin).
#[test]
fn a_point_inside_the_singularity_margin_is_refused_naming_that_margin() {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    let plan = plan::from_strokes(&placement(&model), &random_strokes(1, 2), &start);
    // No UR5 configuration has |det J_b| near 1 m³ (its largest is about 0.1).
    let det_margin = 0.75;
    match trajectory::plan_trajectory(
        &ctx,
        &plan,
        &q0,
        &MotionLimits::default(),
        &PathOptions::default(),
        det_margin,
    ) {
        Err(e) => match e.reason {
            PreflightReason::NearSingular { margin, .. } => assert_eq!(margin, det_margin),
            other => panic!("refused for another reason: {other}"),
        },
        Ok(_) => panic!("planned through points inside the margin"),
    }
}
