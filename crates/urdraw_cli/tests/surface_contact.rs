//! A surface the planner does not know, and the pen's spring: judged from the world — the
//! contact force an independent check (`contact_check.py`: numpy kinematics, the SPEC as
//! documented) computes from the recorded states — not from the planner's figures.

use std::path::Path;

use serde_json::Value;

use crate::sim_server::python;
use crate::support::{assert_fails, out_dir, urdraw};

/// `contact_check.py RUN_DIR METHOD ARGS…`'s measures.
pub fn check(run: &Path, method: &str, args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/contact_check.py");
    let out = std::process::Command::new(python())
        .arg(&script)
        .arg(run)
        .arg(method)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "contact_check.py failed (./scripts/test installs numpy in .venv): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

/// The default board (the one a drawing uses without `--board`) as `paths --json` reports
/// it: what a SPEC is relative to.
pub fn default_board() -> String {
    let doc = crate::support::json_of(&["paths", "text", "I", "--json", "-"]);
    doc["board"].to_string()
}

pub fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_surface_the_plan_implies_is_inked_with_the_spring_half_pressed() {
    let _machine = crate::shared();
    let dir = out_dir("contact-default");
    let d = dir.to_str().unwrap();
    let out = urdraw(&["draw", "t", "--method", "ik", "--quiet", "--out", d]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("contact: ink covers"), "{stdout}");
    let run = &summary(&dir)["runs"][0];
    let m = check(&dir, "ik", &[]);
    assert!(f(&m, "max_force_error_n") < 1e-5, "{m}");
    assert_eq!(m["recorded_states_with_force"], m["states"], "{m}");
    // The record's coverage is the world's.
    assert!(f(&m, "coverage") >= 0.995, "{m}");
    assert!(
        (f(run, "ink_coverage") - f(&m, "coverage")).abs() < 2e-3,
        "{run} {m}"
    );
    // 1 mm into a 0.5 N/mm spring: 0.5 N, give or take the tracking error.
    for key in ["min_force_n", "max_force_n"] {
        assert!((f(&m, key) - 0.5).abs() < 0.05, "{key}: {m}");
    }
    assert!((f(run, "max_contact_force_n") - f(&m, "max_force_n")).abs() < 1e-5);
    assert_eq!(run["ink_strokes"], 2);
    assert_eq!(run["messages"], serde_json::json!([]), "{run}");
    let report = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(!report.contains("class=\"missing\"") && report.contains("Pen contact force"));
}

#[test]
fn a_board_3_mm_low_and_tilted_1_degree_is_barely_inked_and_the_run_says_so() {
    let _machine = crate::shared();
    let dir = out_dir("contact-low");
    let d = dir.to_str().unwrap();
    let spec = "offset_mm=-3,tilt_deg=1,tilt_axis_deg=30";
    let out = urdraw(&[
        "draw",
        "t",
        "--method",
        "ik",
        "--quiet",
        "--surface",
        spec,
        "--out",
        d,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let reference = default_board();
    let m = check(
        &dir,
        "ik",
        &["--surface", spec, "--reference-board", &reference],
    );
    assert!(f(&m, "max_force_error_n") < 1e-5, "{m}");
    assert!(f(&m, "coverage") < 0.5, "{m}");
    let run = &summary(&dir)["runs"][0];
    assert!(
        (f(run, "ink_coverage") - f(&m, "coverage")).abs() < 2e-3,
        "{run} {m}"
    );
    assert!(f(run, "contact_lost_m") > 0.1, "{run}");
    let note = run["messages"][0].as_str().unwrap_or_default();
    assert!(
        note.contains("contact was lost") && note.contains("% of the planned pen-down length"),
        "{run}"
    );
    assert!(stdout.contains("note: the ink covers"), "{stdout}");
    // The report marks in red where the pen was down without ink: the bar and the stem.
    let report = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert_eq!(report.matches("class=\"missing\"").count(), 2);
    assert!(report.contains("Pen contact force"));
}

#[test]
fn a_board_6_mm_high_makes_a_protective_stop_at_the_tick_the_force_passes_the_limit() {
    let _machine = crate::shared();
    let dir = out_dir("contact-high");
    let d = dir.to_str().unwrap();
    let spec = "offset_mm=6";
    let out = urdraw(&[
        "draw",
        "text",
        "Hi",
        "--method",
        "ik",
        "--quiet",
        "--surface",
        spec,
        "--out",
        d,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("protective stop: the pen's contact force reached")
            && stderr.contains("N, over the limit 20.0 N"),
        "{stderr}"
    );
    let reference = default_board();
    let m = check(
        &dir,
        "ik",
        &["--surface", spec, "--reference-board", &reference],
    );
    assert!(f(&m, "max_force_error_n") < 1e-5, "{m}");
    // The world's first tick over 20 N is the last state recorded: the arm stopped there,
    // and nothing was sent after it.
    let states = m["states"].as_u64().unwrap();
    assert_eq!(m["first_over_max"].as_u64(), Some(states - 1), "{m}");
    assert_eq!(m["commands_after_last_state"], 0, "{m}");
    // One tick of the fastest descent (0.25 m/s) into the rigid part: at most 50 N more.
    assert!(
        f(&m, "max_force_any_n") < 20.0 + 100_000.0 * 0.25 * 0.002,
        "{m}"
    );
    let events = std::fs::read_to_string(dir.join("ik/run.jsonl")).unwrap();
    let last = events.lines().last().unwrap();
    assert!(
        last.contains("\"event\":\"error\"") && last.contains("protective stop"),
        "{last}"
    );
}

#[test]
fn force_mode_holds_the_pen_force_on_a_board_that_is_low_tilted_and_bowed() {
    let _machine = crate::shared();
    let spec = "offset_mm=-2,tilt_deg=1,tilt_axis_deg=30,bow_mm=1.5";
    let reference = default_board();
    for (method, source) in [("ik", vec!["text", "urdraw"]), ("rr", vec!["t"])] {
        let dir = out_dir("contact-force");
        let mut args = vec!["draw"];
        args.extend(&source);
        args.extend([
            "--method",
            method,
            "--quiet",
            "--contact",
            "force",
            "--pen-force-n",
            "1",
            "--surface",
            spec,
            "--out",
            dir.to_str().unwrap(),
        ]);
        let out = urdraw(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let m = check(
            &dir,
            method,
            &[
                "--surface",
                spec,
                "--reference-board",
                &reference,
                "--pen-force-n",
                "1",
            ],
        );
        assert!(f(&m, "max_force_error_n") < 1e-5, "{m}");
        // From each stroke's confirmed contact on: within ±0.3 N of 1 N.
        assert!(
            f(&m, "force_within_0_3_n_fraction") >= 0.95,
            "{method}: {m}"
        );
        assert!(f(&m, "coverage") >= 0.99, "{method}: {m}");
        let limits = crate::motion_limits::check_limits(&dir, method);
        crate::motion_limits::assert_within_limits(&limits, method);
    }
}

#[test]
fn surface_and_pen_options_are_checked_naming_the_value() {
    for (args, needle) in [
        (
            &["--surface", "offset=1"][..],
            "--surface `offset=1`: unknown key `offset`",
        ),
        (
            &["--surface", "tilt_deg=50"],
            "tilt_deg must be within -45–45 °, got 50",
        ),
        (
            &["--pen-spring", "5"],
            "--pen-spring `5`: `5` is not TRAVEL_MM,N_PER_MM",
        ),
        (
            &["--press-mm", "30"],
            "--press-mm must be within 0–20 mm, got 30",
        ),
        (
            &["--max-contact-force-n", "0"],
            "--max-contact-force-n must be within 0.5–500 N, got 0",
        ),
        (
            &["--surface-board", "0,0,0"],
            "--surface-board needs 2 or 3 points",
        ),
    ] {
        let mut all = vec!["draw", "t", "--dry-run"];
        all.extend_from_slice(args);
        assert_fails(&all, needle);
    }
}

/// `teach --surface` on the simulator says how each taught pose meets the true surface: the
/// T's start is pressed 1 mm into the surface the default board implies, so 3 mm lower it is
/// 2 mm above, 0.5 mm higher it presses 1.5 mm into the 0.5 N/mm spring; `sim-server`
/// takes the same options.
#[test]
fn teach_says_how_a_taught_pose_meets_the_surface() {
    let _machine = crate::shared();
    let dir = out_dir("teach-surface");
    let joints = dir.join("joints.txt");
    std::fs::write(&joints, format!("{}\n", crate::sim_server::T_START)).unwrap();
    let out = dir.join("taught.toml");
    for (spec, needle) in [
        (
            "offset_mm=-3",
            "`a`: the pen is 2.00 mm above the surface (no contact)",
        ),
        (
            "offset_mm=0.5",
            "`a`: the pen is 1.50 mm into the surface, pressing 0.75 N",
        ),
    ] {
        let run = urdraw(&[
            "teach",
            "--points",
            "a",
            "--joints-file",
            joints.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--surface",
            spec,
        ]);
        let stdout = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success() && stdout.contains(needle), "{stdout}");
    }
    assert_fails(
        &["sim-server", "--surface", "bow=1"],
        "--surface `bow=1`: unknown key `bow`",
    );
}
