//! Motion a real arm can follow: measured from the recorded 500 Hz states by an
//! independent check (`motion_check.py`: numpy forward kinematics from summary.json's D-H
//! numbers, and TOPP-RA from PyPI's `toppra` for the time-optimal bound of each exact stroke),
//! not from the planner's own numbers.

use std::path::Path;

use serde_json::Value;

use crate::sim_server::python;
use crate::support::urdraw;

/// `motion_check.py RUN_DIR METHOD [--circle]`'s measures.
pub fn check(run: &Path, method: &str, circle: bool) -> Value {
    measure(run, method, if circle { &["--circle"] } else { &[] })
}

/// `motion_check.py RUN_DIR METHOD --limits-only`: the speeds and accelerations alone, for
/// strokes of any shape.
pub fn check_limits(run: &Path, method: &str) -> Value {
    measure(run, method, &["--limits-only"])
}

fn measure(run: &Path, method: &str, flags: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/motion_check.py");
    let out = std::process::Command::new(python())
        .arg(&script)
        .arg(run)
        .arg(method)
        .args(flags)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "motion_check.py failed (./scripts/test installs numpy and toppra==0.6.10 in .venv): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The working limits (URScript's defaults) in the recorded states.
pub fn assert_within_limits(m: &Value, what: &str) {
    for (key, limit) in [
        ("max_joint_speed_rad_per_s", 1.0),
        ("max_joint_accel_rad_per_s2", 1.4),
        ("max_pen_speed_down_m_per_s", 0.25),
        ("max_pen_accel_down_m_per_s2", 1.2),
    ] {
        let v = f(m, key);
        assert!(v <= limit, "{what}: {key} = {v}, over {limit}");
    }
}

#[test]
fn every_method_draws_the_t_within_the_limits_steadily_and_near_the_time_optimal_bound() {
    let _machine = crate::shared();
    let dir = crate::support::out_dir("t");
    let out = urdraw(&["draw", "t", "--quiet", "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for method in ["ik", "rr", "jt"] {
        let m = check(&dir, method, false);
        assert_within_limits(&m, method);
        let strokes = m["strokes"].as_array().unwrap();
        assert_eq!(strokes.len(), 2, "{method}: the bar and the stem");
        for s in strokes {
            let name = format!("{method} {}→{}", s["from"], s["to"]);
            assert!(f(s, "deviation_m") <= 0.0005, "{name}: {s}");
            // Steady over the middle 60% of the stroke's length.
            assert!(f(s, "middle_speed_spread") <= 0.05, "{name}: {s}");
            // Rest to rest within 1.15× TOPP-RA's bound of the exact line.
            let ratio = f(s, "duration_s") / f(s, "toppra_s");
            assert!(ratio <= 1.15, "{name}: {ratio:.3}× the time-optimal: {s}");
            assert!(ratio >= 1.0, "{name}: faster than the bound? {s}");
        }
    }
    // The planner's own numbers agree with what was measured.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for run in summary["runs"].as_array().unwrap() {
        assert!(f(run, "max_joint_accel_rad_per_s2") <= 1.4);
        assert!(f(run, "max_tcp_speed_m_per_s") <= 0.25);
        assert!(f(run, "time_optimal_duration_s") <= f(run, "planned_duration_s"));
        assert!((f(run, "planned_duration_s") - f(run, "duration_s")).abs() < 1e-9);
    }
    assert_eq!(summary["setup"]["limits"]["motion"], "tracked");
    assert_eq!(summary["setup"]["limits"]["joint_accel_rad_per_s2"][0], 1.4);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_filled_disk_is_one_stroke_near_its_circle_and_its_time_optimal_duration() {
    let _machine = crate::shared();
    let dir = crate::support::out_dir("disk");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("disk.png");
    // A disk of 60 px radius on 200 × 200 px.
    image::GrayImage::from_fn(200, 200, |x, y| {
        let (dx, dy) = (x as f64 - 99.5, y as f64 - 99.5);
        image::Luma([if dx * dx + dy * dy <= 60.0 * 60.0 {
            0
        } else {
            255
        }])
    })
    .save(&png)
    .unwrap();
    let run = dir.join("run");
    let out = urdraw(&[
        "draw",
        "image",
        png.to_str().unwrap(),
        "--method",
        "ik",
        "--quiet",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = check(&run, "ik", true);
    assert_within_limits(&m, "disk");
    let strokes = m["strokes"].as_array().unwrap();
    assert_eq!(strokes.len(), 1, "one outline: {m}");
    let s = &strokes[0];
    assert!(f(s, "circle_deviation_m") <= 0.0005, "{s}");
    // Rest to rest round the exact circle: TOPP-RA with the pen's acceleration counted in
    // full (tangential and centripetal).
    let ratio = f(s, "duration_s") / f(s, "toppra_s");
    assert!(ratio <= 1.25, "{ratio:.3}× the circle's time-optimal: {s}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--preset matlab` keeps the original project's regulation: the per-waypoint errors and
/// step counts of the T are those it gave before tracking existed (urdraw at 48e9c5d).
#[test]
fn the_matlab_preset_reproduces_its_figures() {
    let _machine = crate::shared();
    let out = urdraw(&["draw", "t", "--preset", "matlab", "--json", "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["setup"]["limits"]["motion"], "point-to-point");
    let golden: Value = serde_json::from_str(include_str!("matlab_t_48e9c5d.json")).unwrap();
    for (run, old) in summary["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(golden.as_array().unwrap())
    {
        let method = run["method"].as_str().unwrap();
        assert_eq!(run["method"], old["method"]);
        for (w, o) in run["waypoints"]
            .as_array()
            .unwrap()
            .iter()
            .zip(old["waypoints"].as_array().unwrap())
        {
            assert_eq!(w["name"], o["name"]);
            assert_eq!(w["iterations"], o["iterations"], "{method} {}", w["name"]);
            for key in ["d_r3_m", "d_so3"] {
                let (a, b) = (f(w, key), f(o, key));
                assert!(
                    (a - b).abs() <= 1e-9,
                    "{method} {} {key}: {a} now, {b} before",
                    w["name"]
                );
            }
        }
    }
}
