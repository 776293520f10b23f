use urdraw_control::DriveOptions;
use urdraw_control::controller::{Method, StepContext};
use urdraw_control::safety::{Safety, SafetyConfig};
use urdraw_control::task_t;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, fk};
use urdraw_record::{
    MethodLog, PlanWaypoint, Preflight, Run, RunEvent, RunLog, RunRecord, Setup, Summary,
};
use urdraw_report::plot::{HLine, Plot, Series, line_plot};
use urdraw_report::{drawing_panel, render};
use urdraw_robot::sim::{SimConfig, SimRobot};

/// The default T drawn by one method, as a run directory would hold it: written through the
/// same record types as `urdraw draw`, so a change to the format cannot pass unnoticed here.
fn t_run(method: Method) -> Run {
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
    let mut log = RunLog::in_memory();
    let report = urdraw_control::run(
        &mut robot,
        &ctx,
        &plan,
        &DriveOptions::new(method),
        &mut log,
    );
    let events: Vec<RunEvent> = log.finish().unwrap();
    let summary = Summary {
        drawing: None,
        fingerprint: None,
        model: "ur5".into(),
        pens: Vec::new(),
        plan: PlanWaypoint::all(&plan),
        preflight: Preflight {
            error: None,
            estimated_duration_secs: None,
            min_abs_det_jb: None,
            ok: true,
            targets: None,
            waypoint: None,
        },
        preset: "urdraw".into(),
        robot: "sim".into(),
        runs: vec![RunRecord::new(&report, robot.ink().len())],
        setup: Some(Setup::new(&model, &pen, &plan, safety.config())),
        spline: None,
        start_joints: urdraw_record::joints(&q0),
        task: "t".into(),
        tcp: "pen".into(),
        waypoints: None,
    };
    Run {
        summary,
        methods: vec![MethodLog {
            method: method.name().to_string(),
            events,
        }],
    }
}

#[test]
fn drawing_panel_of_the_t_is_stable() {
    let run = t_run(Method::Ik);
    let panel = drawing_panel(&run.summary, &run.methods[0].events, "drawing-ik").unwrap();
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

/// The report without the goal frames of the arm views (`"goals":[…]` in its data), and the
/// goal frames.
fn split_goals(html: &str) -> (String, String) {
    let start = html.find("\"goals\":").expect("goal frames");
    let end = start
        + html[start..]
            .find("},\"methods\":")
            .expect("the methods after the scene");
    (
        format!("{}{}", &html[..start], &html[end..]),
        html[start..end].to_string(),
    )
}

/// `html` without its plots, and its arm views without their scale bars: what an old run's
/// report has in common with the one written then, now that the plots' legends are laid out
/// anew (issue 14) and issue 12 added three plots. Returns that and the plots' titles.
fn without_plots(html: &str) -> (String, Vec<String>) {
    let mut out = html.to_string();
    let mut titles = Vec::new();
    while let Some(start) = out.find("<svg class=\"plot\"") {
        let mut end = start + out[start..].find("</svg>").expect("the plot's end") + "</svg>".len();
        if out[end..].starts_with('\n') {
            end += 1;
        }
        let plot = &out[start..end];
        if let Some(t) = plot.split("font-weight=\"bold\">").nth(1) {
            titles.push(t.split('<').next().unwrap_or_default().to_string());
        }
        out.replace_range(start..end, "");
    }
    while let Some(start) = out.find("<g class=\"scale\"") {
        let end = start
            + out[start..]
                .find("100 mm</text>")
                .expect("the scale's label")
            + "100 mm</text>".len();
        out.replace_range(start..end, "");
    }
    (out, titles)
}

#[test]
fn old_run_directories_report_identically() {
    // Run directories written before the record crate, with the reports written then: the
    // same content but for the plots' layout and the scale bars (checked by the plot
    // snapshots) and the goal frames.
    let fixtures =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../urdraw_record/tests/fixtures");
    for name in ["t-ik", "svg-ik"] {
        let dir = fixtures.join(name);
        let run = urdraw_record::load(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        let rendered = render(&run).unwrap();
        // Streamed from the directory (twice over each run.jsonl), the same page.
        assert!(
            urdraw_report::render_dir(&dir).unwrap() == rendered,
            "{name}: render_dir"
        );
        assert_eq!(
            rendered.matches("<g class=\"scale\"").count(),
            3,
            "{name}: a scale bar per arm view"
        );
        let (html, titles) = without_plots(&rendered);
        let (old, old_titles) =
            without_plots(&std::fs::read_to_string(dir.join("report.html")).unwrap());
        // Every plot of then, in order, and the three motion plots of issue 12.
        let motion = ["Joint accelerations", "Pen speed", "Pen acceleration"];
        let kept: Vec<&String> = titles
            .iter()
            .filter(|t| !motion.contains(&t.as_str()))
            .collect();
        assert_eq!(kept, old_titles.iter().collect::<Vec<_>>(), "{name}");
        assert_eq!(titles.len(), old_titles.len() + 3, "{name}");
        let (html_rest, goals) = split_goals(&html);
        let (old_rest, old_goals) = split_goals(&old);
        assert!(
            html_rest == old_rest,
            "{name}: the report differs from the one written then ({} vs {} bytes)",
            html.len(),
            old.len()
        );
        // The one difference, a bug the typed record found: the old report read
        // `setup.pen_rotation` (rows) as a flat list, found no nine numbers, and drew every
        // goal frame with base axes. The pen points down into the board, so its z axis (the
        // frame's fourth point) now ends 15 mm *below* each goal.
        assert_ne!(goals, old_goals, "{name}");
        let numbers: Vec<f64> = goals
            .trim_start_matches("\"goals\":")
            .split(['[', ']', ','])
            .filter_map(|t| t.parse().ok())
            .collect();
        assert_eq!(numbers.len() % 12, 0, "{name}: four points per goal frame");
        for frame in numbers.chunks(12) {
            let (origin_z, z_end_z) = (frame[2], frame[11]);
            assert!(
                (origin_z - z_end_z - 15.0).abs() < 0.2,
                "{name}: the pen's z axis should point down: {frame:?}"
            );
        }
    }
}
