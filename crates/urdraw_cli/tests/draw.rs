use std::path::Path;

use serde_json::Value;
use urdraw_control::plan::distance_to_segment_m;
use urdraw_control::task_t::WAYPOINT_NAMES;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, JointVector, Vec3, fk};
use urdraw_path::drawing::segment_distance;

use crate::support::urdraw;

pub fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn xyz(v: &Value) -> Vec3 {
    let a = crate::support::floats(v);
    Vec3::new(a[0], a[1], a[2])
}

#[test]
fn draw_t_all_methods_reach_every_waypoint_with_straight_strokes() {
    let _machine = crate::shared();
    let dir = crate::support::out_dir("all");
    let out = urdraw(&[
        "draw",
        "t",
        "--method",
        "all",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in WAYPOINT_NAMES {
        assert!(stdout.contains(name), "table lacks {name}:\n{stdout}");
    }
    assert!(
        stdout.contains("IK d_SO3") && stdout.contains("JT d_R3 m"),
        "{stdout}"
    );
    assert!(stdout.contains("max stroke deviation"), "{stdout}");

    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["task"], "t");
    assert_eq!(summary["robot"], "sim");
    assert_eq!(summary["model"], "ur5");
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    let points: Vec<Vec3> = summary["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| xyz(&w["xyz_m"]))
        .collect();
    let bar = (points[0], points[1]);
    let stem = (points[3], points[4]);
    let model = DhModel::ur5();
    let pen = tool0_from_pen();
    for run in runs {
        let method = run["method"].as_str().unwrap();
        assert_eq!(run["status"], "ok", "{method}");
        let waypoints = run["waypoints"].as_array().unwrap();
        assert_eq!(waypoints.len(), 6);
        for (w, planned) in waypoints
            .iter()
            .zip(summary["waypoints"].as_array().unwrap())
        {
            assert_eq!(w["reached"], true);
            // Strokes end at rest on their waypoints; the one pen-up move blends past
            // `middle_up` within 1 mm (measured at the tick after the blend's middle).
            let bound = match (planned["on_board"].as_bool().unwrap(), method) {
                (false, _) => 1.001e-3,
                (true, "ik") => 1e-9,
                (true, _) => 1e-4,
            };
            let d = w["d_r3_m"].as_f64().unwrap();
            assert!(d <= bound, "{method} {}: d_R3 = {d}", w["name"]);
            assert!(w["d_so3"].as_f64().unwrap() < 2e-3, "{method}");
            assert!(w["iterations"].as_u64().is_some());
        }
        for key in ["max_stroke_deviation_m", "duration_s", "min_abs_det_jb"] {
            assert!(run[key].as_f64().is_some(), "{method}: {key}");
        }
        assert!(run["safety_violations"].as_array().unwrap().is_empty());

        // The straight-stroke bound, recomputed here from the recorded states: between the
        // `start` and `end` arrivals the pen is on the bar, between `middle` and
        // `vertical_end` on the stem.
        let events = read_jsonl(&dir.join(method).join("run.jsonl"));
        let mut leg: Option<(Vec3, Vec3)> = None;
        let mut worst: f64 = 0.0;
        let mut states = 0;
        let mut last_t = -1.0;
        for e in &events {
            let t = e["t"].as_f64().unwrap();
            assert!(t >= last_t, "{method}: events out of time order");
            last_t = t;
            match e["event"].as_str().unwrap() {
                "waypoint" => {
                    leg = match e["name"].as_str().unwrap() {
                        "start" => Some(bar),
                        "middle" => Some(stem),
                        _ => None,
                    }
                }
                "state" => {
                    states += 1;
                    if let Some((a, b)) = leg {
                        let q: Vec<f64> = e["q"]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|x| x.as_f64().unwrap())
                            .collect();
                        let p =
                            fk::base_from_tcp(&model, &pen, &JointVector::from_column_slice(&q))
                                .translation();
                        worst = worst.max(distance_to_segment_m(&p, &a, &b));
                    }
                }
                "command" => {
                    assert_eq!(e["q"].as_array().unwrap().len(), 6);
                    assert!(e["duration_s"].as_f64().unwrap() > 0.0);
                }
                _ => {}
            }
        }
        assert!(states > 100, "{method}: {states} states");
        assert!(
            worst <= 0.0005,
            "{method}: pen left its stroke by {worst} m"
        );
        let reported = run["max_stroke_deviation_m"].as_f64().unwrap();
        assert!(
            (reported - worst).abs() < 1e-9,
            "{method}: reported {reported}, measured {worst}"
        );

        // The ink: the two strokes of a T and nothing else.
        let svg = std::fs::read_to_string(dir.join(method).join("drawing.svg")).unwrap();
        let ink = crate::drawings::polylines(&svg, "ink");
        assert_eq!(ink.len(), 2, "{method}: {} ink strokes", ink.len());
        // drawing.svg is in board millimetres: the T's board has its x along the bar and its
        // y away from the stem (the T upright), its origin on the base axis.
        let rows = &summary["setup"]["base_from_board"];
        let cell = |i: usize, j: usize| rows[i][j].as_f64().unwrap();
        let mm = |v: Vec3| {
            let d = v - Vec3::new(cell(0, 3), cell(1, 3), cell(2, 3));
            let along = |j: usize| (0..3).map(|i| cell(i, j) * d[i]).sum::<f64>() * 1e3;
            [along(0), along(1)]
        };
        let on = |p: &[f64; 2], (a, b): (Vec3, Vec3)| segment_distance(p, &mm(a), &mm(b));
        for (stroke, expected) in ink.iter().zip([bar, stem]) {
            for p in stroke {
                assert!(
                    on(p, expected) <= 0.5 + 1e-3,
                    "{method}: ink at {p:?} off its stroke"
                );
            }
            let first = stroke.first().unwrap();
            let last = stroke.last().unwrap();
            let (a, b) = (mm(expected.0), mm(expected.1));
            let d =
                |p: &[f64; 2], q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            assert!(
                d(first, a) < 0.5 && d(last, b) < 0.5,
                "{method}: stroke ends {first:?} {last:?}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn matlab_preset_reproduces_the_original_tolerances() {
    let _machine = crate::shared();
    let out = urdraw(&[
        "draw", "t", "--method", "rr", "--preset", "matlab", "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    let run = &summary["runs"][0];
    for w in run["waypoints"].as_array().unwrap() {
        assert!(w["d_r3_m"].as_f64().unwrap() < 0.005);
    }
    // Point-to-point RR still reaches, but its strokes are no longer guaranteed straight.
    assert!(run["max_stroke_deviation_m"].as_f64().is_some());
}

fn assert_no_commands(dir: &Path) {
    for method in ["ik", "rr", "jt"] {
        let path = dir.join(method).join("run.jsonl");
        let events = read_jsonl(&path);
        assert!(
            events.iter().all(|e| e["event"] != "command"),
            "{method}: a command was sent"
        );
        assert_eq!(
            events.last().unwrap()["event"],
            "error",
            "{method}: run.jsonl lacks the error"
        );
    }
}

fn assert_fails_naming(args: &[&str], needles: &[&str]) -> String {
    let out = urdraw(args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(1),
        "urdraw {args:?}: a task failure exits 1"
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
    for n in needles {
        assert!(
            stderr.contains(n),
            "urdraw {args:?}: `{stderr}` lacks `{n}`"
        );
    }
    stderr
}

#[test]
fn bad_taught_poses_fail_before_any_command() {
    let _machine = crate::shared();
    // Unreachable.
    let dir = crate::support::out_dir("unreachable");
    assert_fails_naming(
        &[
            "draw",
            "t",
            "--start-pose",
            "1.5,0,0.05",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["start", "unreachable"],
    );
    // Unsafe: the pen below the table top.
    let dir = crate::support::out_dir("unsafe");
    assert_fails_naming(
        &[
            "draw",
            "t",
            "--start-pose",
            "0.44,-0.11,-0.01",
            "--end-pose",
            "0.45,-0.01,-0.01",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["waypoint start", "z_min"],
    );
    assert_no_commands(&dir);
    // A T whose bar runs out of the box through x_min.
    let dir = crate::support::out_dir("leaves");
    assert_fails_naming(
        &[
            "draw",
            "t",
            "--start-pose",
            "0.55,0.2,0.05",
            "--end-pose",
            "0.65,0.25,0.05",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["waypoint end", "safety box through face x_min"],
    );
    assert_no_commands(&dir);
    // A T whose stem swings the arm over its shoulder: with the pen straight down the
    // elbow's frame reaches the box's x_max face on the way (the branch flip beyond it is
    // the control tests' case).
    let dir2 = crate::support::out_dir("branch");
    let end = format!(
        "{},{},0.05",
        0.35 + 0.5 * 2f64.cos(),
        -0.2 + 0.5 * 2f64.sin()
    );
    assert_fails_naming(
        &[
            "draw",
            "t",
            "--start-pose",
            "0.35,-0.2,0.05",
            "--end-pose",
            &end,
            "--out",
            dir2.to_str().unwrap(),
        ],
        &[
            "waypoint vertical_end",
            "joint 3 frame leaves the safety box through face x_max",
        ],
    );
    assert_no_commands(&dir2);
    let _ = std::fs::remove_dir_all(&dir2);
    // A singular start (wrist: θ5 = 0).
    let dir = crate::support::out_dir("singular");
    assert_fails_naming(
        &[
            "draw",
            "t",
            "--start-joints",
            "2.7498,-1.0955,1.6680,0.9983,0,-1.9626",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["start", "singular"],
    );
    assert_no_commands(&dir);
    // NaN and wrong counts are input errors: exit 2.
    for args in [
        vec!["draw", "t", "--start-joints", "1,2,NaN,4,5,6"],
        vec!["draw", "t", "--end-joints", "1,2,3"],
        vec!["draw", "t", "--speed-limit", "4"],
        vec!["draw", "t", "--method", "xx"],
    ] {
        let out = urdraw(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
    for d in ["unreachable", "unsafe", "leaves", "singular"] {
        let _ = std::fs::remove_dir_all(crate::support::out_dir(d));
    }
}

#[test]
fn iteration_cap_stops_the_robot_and_says_so() {
    let _machine = crate::shared();
    // Regulation (`--motion straight`): the cap is on the steps to one target.
    let dir = crate::support::out_dir("cap");
    let stderr = assert_fails_naming(
        &[
            "draw",
            "t",
            "--method",
            "jt",
            "--motion",
            "straight",
            "--max-iterations",
            "100",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["iteration cap 100", "end"],
    );
    assert!(stderr.contains("stopped"), "{stderr}");
    let events = read_jsonl(&dir.join("jt").join("run.jsonl"));
    let last = events.last().unwrap();
    assert_eq!(last["event"], "error");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"][0]["iterations"], 100);
    assert_eq!(summary["setup"]["limits"]["motion"], "straight");
    // Tracking: the cap is on JT's inner iterations in one tick; nothing is sent after it.
    let stderr = assert_fails_naming(
        &[
            "draw",
            "t",
            "--method",
            "jt",
            "--max-iterations",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["iteration cap 2", "stopped"],
    );
    let events = read_jsonl(&dir.join("jt").join("run.jsonl"));
    let error_at = events.iter().position(|e| e["event"] == "error").unwrap();
    assert!(
        events[error_at..].iter().all(|e| e["event"] != "command"),
        "{stderr}: a command after the error"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_end_taught_off_the_board_plane_is_warned_about() {
    let _machine = crate::shared();
    // The default end, 1.6 mm higher: the T still plans, with a warning.
    let out = urdraw(&[
        "draw",
        "t",
        "--end-pose=0.452591,-0.013126,0.051602",
        "--dry-run",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("the end pose is 1.6 mm above the start's"),
        "{stderr}"
    );
    // The default T has none.
    let out = urdraw(&["draw", "t", "--dry-run"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
}
