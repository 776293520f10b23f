use serde_json::{Value, json};
use urdraw_control::controller::{Method, StepContext};
use urdraw_control::driver::{self, DriveOptions, Event, EventSink};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, fk};
use urdraw_report::plot::{HLine, Plot, Series, line_plot};
use urdraw_report::{RunFiles, drawing_panel, render};
use urdraw_robot::sim::{SimConfig, SimRobot};

struct States(Vec<Value>);

impl EventSink for States {
    fn event(&mut self, event: &Event<'_>) {
        match event {
            Event::State(s) => self.0.push(json!({"t": s.t_secs, "event": "state", "q": s.q.as_slice()})),
            Event::Iteration { t_secs, waypoint, err } => self.0.push(
                json!({"t": t_secs, "event": "iteration", "waypoint": waypoint, "v_m": err.v_m, "w_rad": err.w_rad}),
            ),
            _ => {}
        }
    }
}

fn rows(m: &nalgebra::Matrix4<f64>) -> Value {
    json!(
        (0..4)
            .map(|r| (0..4).map(|c| m[(r, c)]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    )
}

/// The default T drawn by one method, as a run directory would hold it.
fn t_run(method: Method) -> RunFiles {
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    let q0 = task_t::default_start_joints();
    let start = fk::base_from_tcp(&model, &pen, &q0);
    let end = fk::base_from_tcp(&model, &pen, &task_t::default_end_joints());
    let plan = task_t::plan_t(&start, &end, 0.02).unwrap();
    let safety = Safety::new(SafetyConfig::default_for(&model));
    let ctx = StepContext {
        model: &model,
        tool0_from_tcp: &pen,
        safety: &safety,
    };
    let config = SimConfig {
        board: Some(plan.board),
        ..SimConfig::default()
    };
    let mut robot = SimRobot::new(model.clone(), pen, q0, config).unwrap();
    let mut sink = States(Vec::new());
    let report = driver::run(
        &mut robot,
        &ctx,
        &plan,
        &DriveOptions::new(method),
        &mut sink,
    );
    let l = model.limits();
    let c = safety.config();
    let summary = json!({
        "task": "t", "robot": "sim", "model": "ur5", "tcp": "pen", "preset": "urdraw",
        "preflight": {"ok": true},
        "setup": {
            "model": {"name": "ur5", "a_m": model.a_m(), "d_m": model.d_m(), "alpha_rad": model.alpha_rad(),
                      "theta_offset_rad": model.theta_offset_rad(), "position_min_rad": l.position_min_rad,
                      "position_max_rad": l.position_max_rad, "speed_max_rad_per_s": l.speed_max_rad_per_s},
            "tool0_from_tcp": rows(&pen.to_matrix()),
            "base_from_board": rows(&plan.board.base_from_board.to_matrix()),
            "safety": {"box_min_in_table_m": c.box_min_in_table_m.as_slice(), "box_max_in_table_m": c.box_max_in_table_m.as_slice(),
                       "joint_radii_m": c.joint_radii_m, "speed_limit_rad_per_s": c.speed_limit_rad_per_s},
        },
        "plan": plan.waypoints.iter().map(|w| json!({"name": w.name, "xyz_m": w.base_from_tcp.translation().as_slice(), "on_board": w.on_board})).collect::<Vec<_>>(),
        "runs": [{
            "method": method.name(), "status": "ok",
            "waypoints": report.waypoints.iter().map(|w| json!({"name": w.name, "d_so3": w.d_so3, "d_r3_m": w.d_r3_m, "iterations": w.iterations, "time_s": w.time_secs, "reached": w.reached})).collect::<Vec<_>>(),
            "max_stroke_deviation_m": report.max_stroke_deviation_m, "duration_s": report.duration_secs,
            "iterations": report.iterations, "min_abs_det_jb": report.min_abs_det_jb,
            "pen_down_length_m": report.pen_down_length_m, "pen_up_length_m": report.pen_up_length_m,
            "safety_violations": [], "messages": [],
        }],
    });
    RunFiles {
        summary,
        events: vec![(method.name().to_string(), sink.0)],
    }
}

#[test]
fn drawing_panel_of_the_t_is_stable() {
    let run = t_run(Method::Ik);
    let panel = drawing_panel(&run.summary, &run.events[0].1, "drawing-ik");
    // Two planned strokes (bar, stem), the ink of both, the pen-up travel.
    assert_eq!(panel.matches("class=\"planned\"").count(), 2);
    assert_eq!(panel.matches("class=\"ink\"").count(), 2);
    assert!(panel.contains("class=\"travel\""));
    insta::assert_snapshot!("t_drawing_panel_ik", panel);
}

#[test]
fn plots_are_stable() {
    let series = [
        Series {
            name: "a".into(),
            color: "#123",
            points: (0..50)
                .map(|k| (k as f64 * 0.1, (k as f64 * 0.3).sin()))
                .collect(),
        },
        Series {
            name: "b".into(),
            color: "#456",
            points: (0..50)
                .map(|k| (k as f64 * 0.1, 0.5 * (k as f64 * 0.2).cos()))
                .collect(),
        },
    ];
    let plot = line_plot(
        &Plot {
            title: "test",
            x_label: "time (s)",
            y_label: "rad",
            log_y: false,
        },
        &series,
        &[HLine {
            y: 1.0,
            label: "limit".into(),
        }],
    );
    insta::assert_snapshot!("line_plot", plot);
    let log = line_plot(
        &Plot {
            title: "log",
            x_label: "iteration",
            y_label: "m",
            log_y: true,
        },
        &[Series {
            name: "err".into(),
            color: "#123",
            points: (0..20).map(|k| (k as f64, 0.5f64.powi(k))).collect(),
        }],
        &[],
    );
    assert!(
        log.contains(">1e-5<") || log.contains(">1e-6<"),
        "log ticks: {log}"
    );
    insta::assert_snapshot!("log_plot", log);
}

#[test]
fn the_report_is_deterministic_and_self_contained() {
    let a = render(&t_run(Method::Rr)).unwrap();
    let b = render(&t_run(Method::Rr)).unwrap();
    assert_eq!(a, b, "the same run must give a byte-identical report");
    for section in [
        "The drawing",
        "Joint angles",
        "Joint speeds",
        "Position error per iteration",
        "Manipulability",
        "safety-box face",
        "d_SO3",
        "play",
    ] {
        assert!(a.contains(section), "the report lacks {section}");
    }
    // Offline: no external resources.
    for needle in ["http://", "https://"] {
        let outside: Vec<&str> = a
            .match_indices(needle)
            .map(|(i, _)| &a[i..(i + 40).min(a.len())])
            .filter(|s| !s.starts_with("http://www.w3.org/2000/svg"))
            .collect();
        assert!(outside.is_empty(), "external references: {outside:?}");
    }
    assert!(
        !a.contains("<link") && !a.contains("src=\""),
        "no fetched scripts or styles"
    );
}
