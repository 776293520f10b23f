//! The preflight checks the moves that run (the matlab preset's joint-space bar), and a run
//! with the controller's D-H table is reported from that table.

use serde_json::Value;

use crate::draw::read_jsonl;
use crate::drawings::{dist_to, polylines};
use crate::sim_server::{T_START, draw_t_over, start_at};
use crate::support::urdraw;

/// Under `--preset matlab` IK moves point to point in joint space. The preflight used to walk
/// straight legs instead, so it checked a path other than the one that runs; here the joint-
/// space bar bows the wrist out through the box's x_min face while the straight bar stays
/// inside. The preflight now checks the joint-space moves: refused, naming the waypoint,
/// nothing sent.
#[test]
fn the_matlab_preflight_checks_the_joint_space_moves_that_run() {
    let _machine = crate::shared();
    let t = [
        "draw",
        "t",
        "--start-pose",
        "0.4837,0.3564,0.05",
        "--end-pose",
        "0.3564,0.4837,0.05",
    ];
    let dir = crate::support::out_dir("matlab");
    let mut args = t.to_vec();
    args.extend([
        "--preset",
        "matlab",
        "--method",
        "ik",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let out = urdraw(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    for needle in [
        "preflight: waypoint end",
        "unsafe path",
        "leaves the safety box through face x_min",
    ] {
        assert!(stderr.contains(needle), "`{stderr}` lacks `{needle}`");
    }
    let events = read_jsonl(&dir.join("ik").join("run.jsonl"));
    assert!(
        events.iter().all(|e| e["event"] != "command"),
        "a command was sent"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["preflight"]["waypoint"], "end");
    // The same T with straight legs passes, and so does matlab RR, which regulates along the
    // straight bar (its preflight walks that line).
    for extra in [
        vec!["--method", "ik"],
        vec!["--preset", "matlab", "--method", "rr"],
    ] {
        let mut args = t.to_vec();
        args.extend(extra.iter().copied());
        args.push("--dry-run");
        let out = urdraw(&args);
        assert!(
            out.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A controller whose D-H table differs from the model's: with `--use-controller-dh` the run
/// moves with the controller's table, and summary.json's `setup` now records that table, so
/// the report recomputes the ink from the same numbers as the run (it used the nominal model:
/// the ink came out shifted by millimetres).
#[test]
fn with_the_controllers_dh_the_report_draws_the_ink_from_its_table() {
    let _machine = crate::alone();
    let dir = crate::support::out_dir("controller-dh");
    std::fs::create_dir_all(&dir).unwrap();
    // A UR5 calibrated 4 mm longer in the upper arm (a2) and 2 mm in d4.
    let model = dir.join("calibrated.toml");
    std::fs::write(
        &model,
        "name = \"ur5\"\n[dh]\na = [0, -0.429, -0.39225, 0, 0, 0]\nd = [0.089159, 0, 0, 0.11115, 0.09465, 0.0823]\nalpha = [1.570796326794897, 0, 0, 1.570796326794897, -1.570796326794897, 0]\n",
    )
    .unwrap();
    let server = start_at(T_START, &["--model-file", model.to_str().unwrap()]);
    let out_run = dir.join("run");
    let out = draw_t_over(&server.host, "ik", &out_run)
        .arg("--use-controller-dh")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("using the controller's D-H table"),
        "{stderr}"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out_run.join("summary.json")).unwrap())
            .unwrap();
    let setup = &summary["setup"]["model"];
    assert_eq!(setup["name"], "ur5-controller");
    assert_eq!(setup["a_m"][1], -0.429, "the controller's a2");
    assert_eq!(setup["d_m"][3], 0.11115, "the controller's d4");
    // The ink as the run traced it (drawing.svg, from the states with the table the run used)
    // and as the report recomputes it from summary.json: the same strokes.
    let traced = polylines(
        &std::fs::read_to_string(out_run.join("ik").join("drawing.svg")).unwrap(),
        "ink",
    );
    let report = polylines(
        &std::fs::read_to_string(out_run.join("report.html")).unwrap(),
        "ink",
    );
    assert_eq!(traced.len(), 2, "the T's two strokes");
    assert_eq!(report.len(), traced.len(), "the report's ink strokes");
    for p in report.iter().flatten() {
        assert!(
            dist_to(p, &traced) < 0.05,
            "report ink {p:?} is off the traced ink"
        );
    }
    for p in traced.iter().flatten() {
        assert!(
            dist_to(p, &report) < 0.05,
            "traced ink {p:?} is missing in the report"
        );
    }
    // `urdraw report` rebuilds the same page from the directory.
    let rebuilt = dir.join("rebuilt.html");
    let out = urdraw(&[
        "report",
        out_run.to_str().unwrap(),
        "--out",
        rebuilt.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&rebuilt).unwrap(),
        std::fs::read_to_string(out_run.join("report.html")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
