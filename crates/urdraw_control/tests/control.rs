use urdraw_control::controller::{
    self, ControlError, ControllerOptions, Method, SingularityPolicy, Step, StepContext,
};
use urdraw_control::safety::{Body, Face, Safety, SafetyConfig, Violation};
use urdraw_control::task_t::{self, t_points};
use urdraw_control::{DriveOptions, Event, EventSink, RunStatus};
use urdraw_kin::frame::table_from_base;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::se3::pose_errors;
use urdraw_kin::{Base, DhModel, JointVector, Pose, Tcp, Vec3, fk};
use urdraw_robot::sim::{SimConfig, SimRobot};

fn ur5() -> DhModel {
    DhModel::ur5()
}

fn default_safety() -> Safety {
    Safety::new(SafetyConfig::default_for(&ur5()))
}

/// Seeded xorshift64 numbers uniform in `[0, 1)`.
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn shifted(pose: &Pose<Base, Tcp>, d: Vec3) -> Pose<Base, Tcp> {
    Pose::from_parts(pose.translation() + d, *pose.rotation())
}

#[test]
fn every_body_and_every_face_is_checked_with_its_distance() {
    let model = ur5();
    let pen = tool0_from_pen();
    let q = task_t::default_start_joints();
    let chain = fk::chain(&model, &q);
    let mut bodies: Vec<(Body, Vec3, f64)> = chain
        .joint_origins()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let r = SafetyConfig::default_for(&model).joint_radii_m[i];
            (Body::Joint(i + 1), (table_from_base() * *p).coords, r)
        })
        .collect();
    let tip = (chain.base_from_tool0() * pen).origin();
    bodies.push((Body::PenTip, (table_from_base() * tip).coords, 0.0));
    assert!(
        default_safety()
            .check_configuration(&model, &pen, &q)
            .is_empty()
    );
    for (body, p, r) in &bodies {
        for (face, axis, is_min) in [
            (Face::XMin, 0, true),
            (Face::XMax, 0, false),
            (Face::YMin, 1, true),
            (Face::YMax, 1, false),
            (Face::ZMin, 2, true),
            (Face::ZMax, 2, false),
        ] {
            // Move one face 3 mm into this body's sphere: exactly this body must break it
            // (others too, if they stick out further), by 3 mm.
            let mut config = SafetyConfig::default_for(&model);
            config.box_min_in_table_m = Vec3::from_element(-10.0);
            config.box_max_in_table_m = Vec3::from_element(10.0);
            if is_min {
                config.box_min_in_table_m[axis] = p[axis] - r + 0.003;
            } else {
                config.box_max_in_table_m[axis] = p[axis] + r - 0.003;
            }
            let violations = Safety::new(config).check_configuration(&model, &pen, &q);
            let found = violations.iter().find_map(|v| match v {
                Violation::OutsideBox {
                    body: b,
                    face: f,
                    distance_m,
                    ..
                } if b == body && *f == face => Some(*distance_m),
                _ => None,
            });
            let d = found
                .unwrap_or_else(|| panic!("{body} through {face:?} not reported: {violations:?}"));
            assert!((d - 0.003).abs() < 1e-12, "{body} {face:?}: {d}");
            let text = violations
                .iter()
                .find(|v| matches!(v, Violation::OutsideBox { body: b, face: f, .. } if b == body && *f == face))
                .unwrap()
                .to_string();
            assert!(
                text.contains(face.name()) && text.contains("3.00 mm"),
                "{text}"
            );
        }
    }
}

#[test]
fn joint_limits_and_speeds_are_violations() {
    let model = ur5();
    let pen = tool0_from_pen();
    let safety = default_safety();
    let mut q = task_t::default_start_joints();
    q[3] = 7.0;
    let v = safety.check_configuration(&model, &pen, &q);
    assert!(
        v.iter()
            .any(|v| matches!(v, Violation::JointPosition { joint: 4, .. }))
    );
    let q0 = task_t::default_start_joints();
    let mut q1 = q0;
    q1[0] += 0.1;
    let (_, v) = safety.check_move(&model, &pen, &q0, &q1, 0.05).unwrap_err();
    assert!(
        matches!(v[0], Violation::JointSpeed { joint: 1, .. }),
        "{v:?}"
    );
    assert!(safety.check_move(&model, &pen, &q0, &q1, 0.1).is_ok());
}

#[test]
fn a_move_is_checked_between_its_ends() {
    // Joint 1 sweeps the pen on an arc: make the box's y_max cut the arc's middle only.
    let model = ur5();
    let pen = tool0_from_pen();
    let q0 = task_t::default_start_joints();
    let mut q1 = q0;
    q1[0] -= 1.0;
    // The largest table y over every body (joint origins and pen tip).
    let y = |q: &JointVector| {
        let chain = fk::chain(&model, q);
        let tip = (chain.base_from_tool0() * pen).origin();
        chain
            .joint_origins()
            .iter()
            .chain([&tip])
            .map(|p| (table_from_base() * *p).coords.y)
            .fold(f64::MIN, f64::max)
    };
    let ends = y(&q0).max(y(&q1));
    let middle = (1..100)
        .map(|k| y(&(q0 + (q1 - q0) * (k as f64 / 100.0))))
        .fold(f64::MIN, f64::max);
    assert!(
        middle > ends + 0.01,
        "the arc should bulge: ends {ends}, middle {middle}"
    );
    let mut config = SafetyConfig::default_for(&model);
    config.box_min_in_table_m = Vec3::from_element(-10.0);
    config.box_max_in_table_m = Vec3::new(10.0, (ends + middle) / 2.0, 10.0);
    config.joint_radii_m = [0.0; 6];
    let safety = Safety::new(config);
    assert!(safety.is_safe(&model, &pen, &q0) && safety.is_safe(&model, &pen, &q1));
    let (at, v) = safety.check_move(&model, &pen, &q0, &q1, 1.0).unwrap_err();
    assert!(at > 0.0 && at < 1.0, "{at}");
    assert!(matches!(
        v[0],
        Violation::OutsideBox {
            face: Face::YMax,
            ..
        }
    ));
}

#[test]
fn t_formulas_match_a_hand_worked_example() {
    // Bar along +y at x = 0.4: the stem points from the middle toward the base axis (−x),
    // as long as the bar.
    let p = t_points(&Vec3::new(0.4, 0.0, 0.05), &Vec3::new(0.4, 0.1, 0.05), 0.02).unwrap();
    let close = |a: Vec3, b: [f64; 3]| (a - Vec3::from(b)).norm() < 1e-15;
    assert!(close(p.middle, [0.4, 0.05, 0.05]));
    assert!(close(p.middle_up, [0.4, 0.05, 0.07]));
    assert!(
        close(p.vertical_end, [0.3, 0.05, 0.05]),
        "{:?}",
        p.vertical_end
    );
    assert!(close(p.vertical_end_up, [0.3, 0.05, 0.07]));
    // A slanted bar: the stem is perpendicular to it and as long.
    let (s, e) = (Vec3::new(0.5, -0.1, 0.05), Vec3::new(0.45, 0.05, 0.05));
    let p = t_points(&s, &e, 0.02).unwrap();
    let stem = p.vertical_end - p.middle;
    assert!(stem.dot(&(e - s)).abs() < 1e-15);
    assert!((stem.norm() - (e - s).norm()).abs() < 1e-15);
    assert!(
        stem.dot(&(Vec3::new(0.0, 0.0, 0.05) - p.middle)) > 0.0,
        "toward the base axis"
    );
    assert!(t_points(&s, &s, 0.02).is_err());
    assert!(t_points(&Vec3::new(0.1, 0.0, 0.0), &Vec3::new(0.2, 0.0, 0.0), 0.02).is_err());
}

fn ctx<'a>(
    model: &'a DhModel,
    pen: &'a Pose<urdraw_kin::Tool0, Tcp>,
    safety: &'a Safety,
) -> StepContext<'a> {
    StepContext {
        model,
        tool0_from_tcp: pen,
        safety,
    }
}

#[test]
fn controller_steps_reduce_the_error_as_the_spec_says() {
    let (model, pen, safety) = (ur5(), tool0_from_pen(), default_safety());
    let ctx = ctx(&model, &pen, &safety);
    let q = task_t::default_start_joints();
    let here = fk::base_from_tcp(&model, &pen, &q);
    let goal = shifted(&here, Vec3::new(0.002, -0.001, 0.0005));
    let options = ControllerOptions::default();
    // IK: one move, exact.
    let Step::Move { q_next, .. } =
        controller::step(Method::Ik, &options, &ctx, &q, &goal).unwrap()
    else {
        panic!("IK should move")
    };
    let (_, d) = pose_errors(&fk::base_from_tcp(&model, &pen, &q_next), &goal);
    assert!(d < 1e-14, "{d}");
    // RR: the error shrinks by about (1 − K) per step.
    let Step::Move { q_next, err, .. } =
        controller::step(Method::Rr, &options, &ctx, &q, &goal).unwrap()
    else {
        panic!("RR should move")
    };
    let (_, d_after) = pose_errors(&fk::base_from_tcp(&model, &pen, &q_next), &goal);
    let ratio = d_after / err.d_r3_m;
    assert!((ratio - 0.5).abs() < 0.01, "RR ratio {ratio}");
    // JT: the error shrinks, not necessarily by much.
    let Step::Move { q_next, err, .. } =
        controller::step(Method::Jt, &options, &ctx, &q, &goal).unwrap()
    else {
        panic!("JT should move")
    };
    let (_, d_after) = pose_errors(&fk::base_from_tcp(&model, &pen, &q_next), &goal);
    assert!(d_after < err.d_r3_m, "JT did not reduce the error");
    // At the goal every method reports convergence.
    for m in [Method::Rr, Method::Jt, Method::Ik] {
        assert!(matches!(
            controller::step(m, &options, &ctx, &q, &here).unwrap(),
            Step::Converged { .. }
        ));
    }
}

#[test]
fn ik_step_names_why_it_cannot_move() {
    let (model, pen, safety) = (ur5(), tool0_from_pen(), default_safety());
    let ctx = ctx(&model, &pen, &safety);
    let q = task_t::default_start_joints();
    let here = fk::base_from_tcp(&model, &pen, &q);
    let options = ControllerOptions::default();
    let far = shifted(&here, Vec3::new(2.0, 0.0, 0.0));
    assert_eq!(
        controller::step(Method::Ik, &options, &ctx, &q, &far).unwrap_err(),
        ControlError::Unreachable
    );
    // Below the table: every solution puts the pen tip through z_min.
    let below = shifted(&here, Vec3::new(0.0, 0.0, -0.06));
    let err = controller::step(Method::Ik, &options, &ctx, &q, &below).unwrap_err();
    assert!(matches!(err, ControlError::AllUnsafe { .. }), "{err}");
    assert!(err.to_string().contains("z_min"), "{err}");
    // A threshold above every solution's |det J_b|: all singular.
    let strict = ControllerOptions {
        det_threshold: 1.0,
        ..options
    };
    let goal = shifted(&here, Vec3::new(0.001, 0.0, 0.0));
    assert!(matches!(
        controller::step(Method::Ik, &strict, &ctx, &q, &goal).unwrap_err(),
        ControlError::AllSingular { .. }
    ));
}

#[test]
fn rr_near_a_singularity_damps_by_default_and_aborts_on_request() {
    let (model, pen, safety) = (ur5(), tool0_from_pen(), default_safety());
    let ctx = ctx(&model, &pen, &safety);
    let mut q = task_t::default_start_joints();
    q[4] = 1e-7; // wrist singular: |det J_b| ≈ 1e-8
    let here = fk::base_from_tcp(&model, &pen, &q);
    let goal = shifted(&here, Vec3::new(0.0, 0.002, 0.0));
    let damped = ControllerOptions::default();
    let Step::Move {
        q_next, damping, ..
    } = controller::step(Method::Rr, &damped, &ctx, &q, &goal).unwrap()
    else {
        panic!("should move")
    };
    assert!(damping > 0.0);
    assert!(
        (q_next - q).norm() < 1.0,
        "damped step stays bounded: {}",
        (q_next - q).norm()
    );
    let abort = ControllerOptions {
        singularity: SingularityPolicy::Abort,
        ..damped
    };
    assert!(matches!(
        controller::step(Method::Rr, &abort, &ctx, &q, &goal).unwrap_err(),
        ControlError::Singular { .. }
    ));
}

#[derive(Default)]
struct Recorder {
    commands: usize,
    errors: Vec<String>,
    after_error_commands: usize,
}

impl EventSink for Recorder {
    fn event(&mut self, event: &Event<'_>) {
        match event {
            Event::Command { .. } => {
                self.commands += 1;
                if !self.errors.is_empty() {
                    self.after_error_commands += 1;
                }
            }
            Event::Error { message, .. } => self.errors.push(message.to_string()),
            _ => {}
        }
    }
}

fn t_setup() -> (
    DhModel,
    Pose<urdraw_kin::Tool0, Tcp>,
    urdraw_control::plan::Plan,
) {
    let model = ur5();
    let pen = tool0_from_pen();
    let start = fk::base_from_tcp(&model, &pen, &task_t::default_start_joints());
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    (model, pen, plan)
}

fn sim(model: &DhModel, plan: &urdraw_control::plan::Plan) -> SimRobot {
    let config = SimConfig {
        board: Some(plan.board),
        ..SimConfig::default()
    };
    SimRobot::new(
        model.clone(),
        tool0_from_pen(),
        task_t::default_start_joints(),
        config,
    )
    .unwrap()
}

#[test]
fn the_default_t_is_drawn_straight_by_every_method() {
    let (model, pen, plan) = t_setup();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    for method in [Method::Ik, Method::Rr, Method::Jt] {
        let options = DriveOptions::new(method);
        urdraw_control::preflight(&ctx, &plan, &options, &task_t::default_start_joints()).unwrap();
        let mut robot = sim(&model, &plan);
        let mut sink = Recorder::default();
        let report = urdraw_control::run(&mut robot, &ctx, &plan, &options, &mut sink);
        assert_eq!(report.status, RunStatus::Ok, "{method:?}");
        assert_eq!(report.waypoints.len(), 6);
        for (w, planned) in report.waypoints.iter().zip(&plan.waypoints) {
            // On the board the strokes end at rest on their waypoints; in the air the one
            // travel move blends past `middle_up` within 1 mm.
            let bound = match (planned.on_board, method) {
                // (measured at the tick after the blend's middle).
                (false, _) => 1.001e-3,
                (true, Method::Ik) => 1e-9,
                (true, _) => 1e-4,
            };
            assert!(
                w.reached && w.d_r3_m <= bound,
                "{method:?} {}: {}",
                w.name,
                w.d_r3_m
            );
        }
        assert!(
            report.max_stroke_deviation_m < 0.0005,
            "{method:?}: {}",
            report.max_stroke_deviation_m
        );
        assert_eq!(robot.ink().len(), 2, "{method:?}: the two strokes of a T");
        assert!(sink.errors.is_empty());
        assert_eq!(sink.commands, report.iterations);
        // The working limits, measured from the recorded states.
        let m = report.motion;
        assert!(m.max_joint_speed_rad_per_s <= 1.0, "{method:?}: {m:?}");
        assert!(m.max_joint_accel_rad_per_s2 <= 1.4, "{method:?}: {m:?}");
        assert!(m.max_tcp_speed_m_per_s <= 0.25, "{method:?}: {m:?}");
        assert!(m.max_tcp_accel_m_per_s2 <= 1.2, "{method:?}: {m:?}");
        let planned = report.planned_duration_secs.unwrap();
        let optimal = report.time_optimal_duration_secs.unwrap();
        assert!(
            optimal <= planned && planned <= optimal * 1.1,
            "{planned} vs {optimal}"
        );
    }
}

#[test]
fn the_iteration_cap_stops_the_run_and_says_so() {
    let (model, pen, plan) = t_setup();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    let options = DriveOptions {
        max_iterations: 50,
        ..DriveOptions::straight(Method::Jt)
    };
    let mut robot = sim(&model, &plan);
    let mut sink = Recorder::default();
    let report = urdraw_control::run(&mut robot, &ctx, &plan, &options, &mut sink);
    let RunStatus::Failed(failure) = &report.status else {
        panic!("should fail")
    };
    assert!(
        matches!(&failure.error, urdraw_control::RunError::IterationCap { cap: 50, waypoint, .. } if waypoint == "end"),
        "{failure:?}"
    );
    let message = failure.to_string();
    assert!(
        message.contains("iteration cap 50") && message.contains("end"),
        "{message}"
    );
    assert_eq!(sink.errors.len(), 1);
    assert_eq!(sink.after_error_commands, 0);
    // Each step a rest-to-rest joint move, one command per tick.
    assert_eq!(report.iterations, 50);
    assert!(sink.commands >= 50);
    assert!(!report.waypoints[1].reached);
    // Tracking: the cap is on JT's inner iterations in one tick.
    let options = DriveOptions {
        max_iterations: 3,
        ..DriveOptions::new(Method::Jt)
    };
    let mut robot = sim(&model, &plan);
    let mut sink = Recorder::default();
    let report = urdraw_control::run(&mut robot, &ctx, &plan, &options, &mut sink);
    let RunStatus::Failed(failure) = &report.status else {
        panic!("should fail")
    };
    assert!(
        matches!(
            &failure.error,
            urdraw_control::RunError::IterationCap { cap: 3, .. }
        ),
        "{failure:?}"
    );
    assert_eq!(sink.errors.len(), 1);
    assert_eq!(sink.after_error_commands, 0);
}

#[test]
fn preflight_rejects_unsafe_and_singular_plans_before_anything_moves() {
    let (model, pen, _) = t_setup();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    let q0 = task_t::default_start_joints();
    let options = DriveOptions::new(Method::Ik);
    // A long bar near the base: drawing the stem swings the shoulder out through y_min.
    let down = *fk::base_from_tcp(&model, &pen, &q0).rotation();
    let s = Vec3::new(0.35, -0.2, 0.05);
    let e = s + Vec3::new(2f64.cos(), 2f64.sin(), 0.0) * 0.5;
    let start: Pose<Base, Tcp> = Pose::from_parts(s, down);
    let end: Pose<Base, Tcp> = Pose::from_parts(e, down);
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    let q_start = urdraw_kin::ik::select_nearest(
        &urdraw_kin::ik::ik_tcp(&model, &pen, &start, &q0),
        &q0,
        model.limits(),
        |_| true,
    )
    .unwrap()
    .0;
    let err = urdraw_control::preflight(&ctx, &plan, &options, &q_start).unwrap_err();
    assert_eq!(err.waypoint, "vertical_end", "{err}");
    // The stem passes over the shoulder singularity: the wrist centre crosses x1 = 0, which
    // flips the shoulder branch with the pen down.
    assert!(
        matches!(
            err.reason,
            urdraw_control::PreflightReason::BranchChange { .. }
        ),
        "{err:?}"
    );
    assert!(
        err.reason
            .to_string()
            .contains("change branch while the pen is down"),
        "{err}"
    );
    // A bar whose far end is past the box's x_min face (table x = −0.6 m), pen down.
    let down = nalgebra::Rotation3::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let start: Pose<Base, Tcp> = Pose::from_parts(Vec3::new(0.55, 0.2, 0.05), down);
    let end: Pose<Base, Tcp> = Pose::from_parts(Vec3::new(0.65, 0.25, 0.05), down);
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    let q_start = urdraw_kin::ik::select_nearest(
        &urdraw_kin::ik::ik_tcp(&model, &pen, &start, &q0),
        &q0,
        model.limits(),
        |q| safety.is_safe(&model, &pen, q),
    )
    .unwrap()
    .0;
    let err = urdraw_control::preflight(&ctx, &plan, &options, &q_start).unwrap_err();
    assert_eq!(err.waypoint, "end", "{err}");
    assert!(
        err.reason
            .to_string()
            .contains("leaves the safety box through face x_min"),
        "{err}"
    );
    // A singular start.
    let (_, _, plan) = t_setup();
    let mut singular = q0;
    singular[4] = 0.0;
    let err = urdraw_control::preflight(&ctx, &plan, &options, &singular).unwrap_err();
    assert!(err.reason.to_string().contains("singular"), "{err}");
}

/// A drawing placed on the default board from the default start: the strokes are fitted
/// into the rectangle, the first one drawn is the one nearest the pen's start (the board
/// origin), the plan starts at the start configuration, and every stroke point is a
/// pen-down waypoint on the board; a start that cannot be reached is named.
#[test]
fn a_drawing_is_placed_from_where_the_pen_starts() {
    use urdraw_control::drawing;
    use urdraw_path::drawing::{Drawing, Pipeline};

    let model = ur5();
    let pen = tool0_from_pen();
    let safety = default_safety();
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let points = drawing::default_board_points(&model, &pen);
    let placement = drawing::placement(&points, None, 0.02).unwrap();
    // Source units, y down: a far square (bottom right on the board) drawn first in the
    // source, and a short line near the top left, which is the board origin once y flips.
    let far = vec![
        [80.0, 80.0],
        [90.0, 80.0],
        [90.0, 90.0],
        [80.0, 90.0],
        [80.0, 80.0],
    ];
    let near = vec![[0.0, 100.0], [10.0, 100.0]];
    let source = Drawing::new(vec![far, near]);
    let placed =
        drawing::place(&ctx, &placement, None, &Pipeline::default(), &source, 1e-6).unwrap();
    assert_eq!(placed.strokes_on_board_m.len(), 2);
    // Fitted at 1 mm per unit, centred: the line is drawn first, from its end at the
    // board's left margin.
    assert_eq!(placed.strokes_on_board_m[0].len(), 2, "the line first");
    let first = placed.strokes_on_board_m[0][0];
    assert!(
        (first[0] - 0.005).abs() < 1e-12 && (first[1] - 0.04).abs() < 1e-12,
        "{first:?}"
    );
    for p in placed.strokes_on_board_m.iter().flatten() {
        assert!((0.005 - 1e-12..=0.095 + 1e-12).contains(&p[0]), "{p:?}");
        assert!((0.005 - 1e-12..=0.095 + 1e-12).contains(&p[1]), "{p:?}");
    }
    let start = fk::base_from_tcp(&model, &pen, &placed.q_start);
    let above = placement.pose_at([0.0, 0.0], 0.02);
    assert!((start.translation() - above.translation()).norm() < 1e-9);
    assert_eq!(placed.plan.waypoints[0].name, "start");
    let down = placed.plan.waypoints.iter().filter(|w| w.on_board).count();
    assert_eq!(down, placed.stats.points);
    // An origin out of reach: the start above it is named with its pose.
    let far_away = [Vec3::new(3.0, 0.0, 0.2), Vec3::new(3.1, 0.0, 0.2)];
    let placement = drawing::placement(&far_away, None, 0.02).unwrap();
    match drawing::place(&ctx, &placement, None, &Pipeline::default(), &source, 1e-6) {
        Err(drawing::DrawingError::Start {
            above_origin_m,
            error,
        }) => {
            assert!((above_origin_m.x - 3.0).abs() < 1e-9);
            assert_eq!(error, ControlError::Unreachable);
        }
        other => panic!("{other:?}"),
    }
    assert!(drawing::placement(&points[..1], None, 0.02).is_err());
}

/// Without `--surface` the simulated surface is the one the plan's board implies: every
/// method reaches the same waypoints with the same errors as without a contact model, and
/// leaves the same ink (the contact rule starts it where the tip comes within 0.6 mm instead
/// of 0.5 mm, on the vertical lowering: the same board points).
#[test]
fn the_implied_surface_changes_neither_waypoint_errors_nor_ink() {
    use urdraw_robot::contact::ContactSettings;
    let (model, pen, plan) = t_setup();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    for method in [Method::Ik, Method::Rr, Method::Jt] {
        let options = DriveOptions::new(method);
        let run = |contact: bool| {
            let config = SimConfig {
                board: Some(plan.board),
                contact: contact
                    .then(|| ContactSettings::default().contact(&plan.board, &plan.board)),
                ..SimConfig::default()
            };
            let mut robot =
                SimRobot::new(model.clone(), pen, task_t::default_start_joints(), config).unwrap();
            let report =
                urdraw_control::run(&mut robot, &ctx, &plan, &options, &mut Recorder::default());
            (report, robot.ink().to_vec())
        };
        let (before, ink_before) = run(false);
        let (after, ink_after) = run(true);
        assert_eq!(after.status, RunStatus::Ok, "{method:?}");
        assert_eq!(before.waypoints, after.waypoints, "{method:?}");
        assert_eq!(before.max_stroke_deviation_m, after.max_stroke_deviation_m);
        assert!(before.contact.is_none());
        let contact = after.contact.unwrap();
        assert!(contact.ink_coverage > 0.995, "{method:?}: {contact:?}");
        assert_eq!(ink_before.len(), ink_after.len(), "{method:?}");
        for (a, b) in ink_before.iter().zip(&ink_after) {
            // The same states inked, and a few more where the pen comes down and lifts.
            assert!(
                b.len() >= a.len() && b.len() <= a.len() + 40,
                "{} {}",
                a.len(),
                b.len()
            );
            // At an offset: the pen rests where it comes down, so a[0] recurs in b.
            assert!(
                (0..=b.len() - a.len()).any(|i| b[i..i + a.len()] == a[..]),
                "{method:?}: the ink without contact is not a run of the ink with it"
            );
        }
    }
}

#[test]
fn box_margins_are_each_bodys_distance_to_the_nearest_face_and_batch_as_one_by_one() {
    let model = ur5();
    let pen = tool0_from_pen();
    let config = SafetyConfig::default_for(&model);
    let safety = Safety::new(config.clone());
    let mut random = uniform(0x9e37_79b9_7f4a_7c15);
    let qs: Vec<JointVector> = (0..1003)
        .map(|_| JointVector::from_fn(|_, _| (random() * 2.0 - 1.0) * std::f64::consts::PI))
        .collect();
    let batch = safety.box_margins_m(&model, &pen, &qs);
    assert_eq!(batch.len(), qs.len());
    let (mut inside, mut outside) = (0, 0);
    for (q, margin) in qs.iter().zip(&batch) {
        assert_eq!(
            margin.to_bits(),
            safety.box_margin_m(&model, &pen, q).to_bits()
        );
        // By hand: every joint's sphere and the pen tip against the six faces, in `table`.
        let chain = fk::chain(&model, q);
        let tip = (chain.base_from_tool0() * pen).origin();
        let points = chain.joint_origins().into_iter().zip(config.joint_radii_m);
        let expected = points
            .chain([(tip, 0.0)])
            .map(|(p, r)| {
                let p = (table_from_base() * p).coords;
                let below = p - config.box_min_in_table_m - Vec3::repeat(r);
                let above = config.box_max_in_table_m - p - Vec3::repeat(r);
                below.min().min(above.min())
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            (margin - expected).abs() < 1e-12,
            "{margin} against {expected}"
        );
        if *margin > 0.0 {
            inside += 1
        } else {
            outside += 1
        }
    }
    // Random joints put the arm both inside the box and through its faces.
    assert!(
        inside > 50 && outside > 50,
        "{inside} inside, {outside} outside"
    );
}

/// JT's tick from starts near and far (a micro-radian, as between ticks, up to 0.3 rad, as
/// after a stop): its steps run on the linearisation, and the answer is measured by FK.
#[test]
fn jt_ticks_reach_the_reference_within_tolerance_from_near_and_far_starts() {
    use urdraw_control::tracking::{JT_TOLERANCE_M, JT_TOLERANCE_RAD, jt_tick};
    use urdraw_control::trajectory::Reference;
    let model = ur5();
    let pen = tool0_from_pen();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    let options = DriveOptions::new(Method::Jt);
    let mut uniform = uniform(0x2412_2026);
    let mut random = move || uniform() * 2.0 - 1.0;
    let mut inner_at = [0usize; 3];
    for i in 0..600 {
        let start = task_t::default_start_joints();
        let q_true = start + JointVector::from_fn(|_, _| 0.4 * random());
        let reference = Reference {
            pose: fk::base_from_tcp(&model, &pen, &q_true),
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
        };
        let size = [1e-6, 1e-3, 0.3][i % 3];
        let q = q_true + JointVector::from_fn(|_, _| size * random());
        let (proposal, err) = jt_tick(&ctx, &options, &q, &q, &q, &reference)
            .unwrap_or_else(|(n, e)| panic!("case {i} ({size} rad): {n} steps, {e:?}"));
        assert!(err.v_m < JT_TOLERANCE_M && err.w_rad < JT_TOLERANCE_RAD);
        let (d_so3, d_r3_m) = pose_errors(
            &fk::base_from_tcp(&model, &pen, &proposal.q),
            &reference.pose,
        );
        assert!(
            d_r3_m < 2.0 * JT_TOLERANCE_M && d_so3 < 2.0 * JT_TOLERANCE_RAD,
            "case {i}"
        );
        inner_at[i % 3] = inner_at[i % 3].max(proposal.inner);
    }
    // Steepest descent, however measured: more steps the farther it starts.
    assert!(inner_at[0] <= inner_at[2], "{inner_at:?}");
}

/// A plan's pens: the waypoint each starts at (by name), the pen, whether it is a change.
fn resumed_spans(plan: &urdraw_control::Plan) -> Vec<(&str, usize, bool)> {
    plan.pens
        .iter()
        .map(|s| {
            (
                plan.waypoints[s.from_waypoint].name.as_str(),
                s.pen,
                s.change,
            )
        })
        .collect()
}

/// A sink that holds each pen change for `hold_secs` of robot time and records the pens and
/// the holds.
struct PenChanger {
    hold_secs: f64,
    pens: Vec<(usize, bool)>,
    /// Per change: how often it was asked, and the longest hold it was told of.
    asked: Vec<(usize, f64)>,
}

impl EventSink for PenChanger {
    fn event(&mut self, event: &Event<'_>) {
        if let Event::Pen { span, .. } = event {
            self.pens.push((span.pen, span.change));
            if span.change {
                self.asked.push((0, 0.0));
            }
        }
    }

    fn holding(&mut self, _span: &urdraw_control::PenSpan, held_secs: f64) -> bool {
        if let Some(last) = self.asked.last_mut() {
            last.0 += 1;
            last.1 = last.1.max(held_secs);
        }
        held_secs < self.hold_secs - 1e-6 // the robot clock's sum of ticks
    }
}

#[test]
fn a_drawing_of_three_pens_holds_at_each_change_and_resumes_with_the_pen_it_was_drawing() {
    use urdraw_control::{drawing, resume};
    use urdraw_path::drawing::{Drawing, Pipeline};

    let model = ur5();
    let pen = tool0_from_pen();
    let safety = default_safety();
    let ctx = ctx(&model, &pen, &safety);
    let points = drawing::default_board_points(&model, &pen);
    let placement = drawing::placement(&points, None, 0.003).unwrap();
    // Two short lines a pen, the pens interleaved in the source.
    let line = |x: f64, y: f64| vec![[x, y], [x + 10.0, y]];
    let source = Drawing::new(vec![
        line(0.0, 0.0),
        line(30.0, 0.0),
        line(60.0, 0.0),
        line(0.0, 20.0),
        line(30.0, 20.0),
        line(60.0, 20.0),
    ]);
    let pen_of = [0, 1, 2, 0, 1, 2];
    let colours = ["#1f77b4", "#d62728", "#2ca02c"].map(String::from);
    let pens = drawing::Pens {
        of: &pen_of,
        colours: &colours,
        labels: &[],
        change_at: None,
    };
    let placed = drawing::place_pens(
        &ctx,
        &placement,
        None,
        &Pipeline::default(),
        &source,
        &pens,
        1e-6,
    )
    .unwrap();
    let plan = &placed.plan;
    assert_eq!(placed.pen_of, [0, 0, 1, 1, 2, 2]);
    // Before the second and third pens' strokes, a stop 100 mm above the board origin.
    let names: Vec<&str> = plan.waypoints.iter().map(|w| w.name.as_str()).collect();
    let at = |name: &str| names.iter().position(|n| *n == name).unwrap();
    assert_eq!(at("pen 2 change") + 1, at("stroke 3 above"));
    assert_eq!(at("pen 3 change") + 1, at("stroke 5 above"));
    let above = placement.pose_at([0.0, 0.0], drawing::PEN_CHANGE_HEIGHT_M);
    let change = &plan.waypoints[at("pen 2 change")].base_from_tcp;
    assert!((change.translation() - above.translation()).norm() < 1e-12);
    let spans: Vec<(usize, usize, bool, &str)> = plan
        .pens
        .iter()
        .map(|s| (s.from_waypoint, s.pen, s.change, s.label.as_str()))
        .collect();
    assert_eq!(
        spans,
        [
            (0, 0, false, "pen 1 of 3 (#1f77b4)"),
            (at("pen 2 change"), 1, true, "pen 2 of 3 (#d62728)"),
            (at("pen 3 change"), 2, true, "pen 3 of 3 (#2ca02c)"),
        ]
    );
    // Drawn: the sink is asked every 0.1 s of the hold until it lets go.
    for method in [Method::Ik, Method::Rr] {
        let options = DriveOptions::new(method);
        let mut robot = SimRobot::new(
            model.clone(),
            pen,
            placed.q_start,
            SimConfig {
                board: Some(plan.board),
                ..SimConfig::default()
            },
        )
        .unwrap();
        let mut sink = PenChanger {
            hold_secs: 0.3,
            pens: Vec::new(),
            asked: Vec::new(),
        };
        let report = urdraw_control::run(&mut robot, &ctx, plan, &options, &mut sink);
        assert_eq!(report.status, RunStatus::Ok, "{method:?}");
        assert_eq!(sink.pens, [(0, false), (1, true), (2, true)], "{method:?}");
        for (asked, held) in &sink.asked {
            assert_eq!(*asked, 4, "{method:?}: asked at 0, 0.1, 0.2 and 0.3 s");
            assert!((held - 0.3).abs() < 1e-6, "{method:?}: held {held} s");
        }
        let change = report
            .waypoints
            .iter()
            .find(|w| w.name == "pen 2 change")
            .unwrap();
        assert!(change.reached && change.d_r3_m < 1e-4, "{change:?}");
    }
    // Resumed after the red pen's first stroke: the red pen first (whatever the holder has
    // now), then the change to green.
    let reached: Vec<&str> = names[..=at("stroke 3 point 2")].to_vec();
    let here = plan.waypoints[at("stroke 3 point 2")].base_from_tcp;
    let resumed = resume::resume(plan, &reached, &here).unwrap();
    let spans = resumed_spans(&resumed.plan);
    assert_eq!(spans, [("resume lift", 1, true), ("pen 3 change", 2, true)]);
    // Resumed at a change: that change, once.
    let reached: Vec<&str> = names[..=at("pen 2 change")].to_vec();
    let here = plan.waypoints[at("pen 2 change")].base_from_tcp;
    let resumed = resume::resume(plan, &reached, &here).unwrap();
    let spans = resumed_spans(&resumed.plan);
    assert_eq!(
        spans,
        [("pen 2 change", 1, true), ("pen 3 change", 2, true)]
    );
}
