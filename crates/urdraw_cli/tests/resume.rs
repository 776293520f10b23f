//! Resume moves the robot only for the drawing it interrupted, and an interrupted run leaves a
//! record whose every line parses.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::support::urdraw;

#[test]
fn resume_refuses_a_directory_that_planned_something_else() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("resume");
    let first = d.join("first");
    let out = urdraw(&[
        "draw",
        "t",
        "--method",
        "ik",
        "--out",
        first.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(first.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["fingerprint"]["task"], "t");
    assert_eq!(summary["fingerprint"]["plan_waypoints"], 6);
    let resume = first.to_str().unwrap();
    let second = d.join("second");
    let second_s = second.to_str().unwrap();
    for (what, extra, needle) in [
        ("task", vec!["draw", "text", "HI"], "task: was t, now text"),
        (
            "pose",
            vec!["draw", "t", "--end-pose", "0.45,-0.02,0.05"],
            "the last waypoint moved",
        ),
        (
            "model",
            vec!["draw", "t", "--model", "ur5e"],
            "model: was ur5, now ur5e",
        ),
        ("TCP", vec!["draw", "t", "--tcp", "0,0,0.2"], "TCP"),
        (
            "the same directory",
            vec!["draw", "t", "--out", resume],
            "same directory",
        ),
    ] {
        let mut args = extra.clone();
        args.extend(["--method", "ik", "--resume", resume]);
        if !args.contains(&"--out") {
            args.extend(["--out", second_s]);
        }
        let out = urdraw(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert!(stderr.contains(needle), "{what}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        // Nothing ran: no run log, and the resumed run's record is untouched.
        assert!(!second.join("ik").exists(), "{what}: a run started");
        let events = crate::draw::read_jsonl(&first.join("ik").join("run.jsonl"));
        assert!(events.iter().any(|e| e["event"] == "waypoint"), "{what}");
    }
    // A later dry run of another pose into the directory leaves no log of the old pose under
    // its summary: resuming the new pose from it finds nothing to continue, and sends nothing.
    let dry = urdraw(&[
        "draw",
        "t",
        "--end-pose",
        "0.45,-0.02,0.05",
        "--dry-run",
        "--out",
        resume,
    ]);
    assert!(
        dry.status.success(),
        "{}",
        String::from_utf8_lossy(&dry.stderr)
    );
    assert!(
        !first.join("ik").exists(),
        "the old run's log is still there"
    );
    let out = urdraw(&[
        "draw",
        "t",
        "--end-pose",
        "0.45,-0.02,0.05",
        "--method",
        "ik",
        "--resume",
        resume,
        "--out",
        second_s,
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!second.join("ik").exists(), "a run started");
    // Restore the first run for the next check.
    let out = urdraw(&["draw", "t", "--method", "ik", "--out", resume]);
    assert!(out.status.success());
    // A directory without a fingerprint (an older run) is refused too.
    let mut old = summary.clone();
    old.as_object_mut().unwrap().remove("fingerprint");
    std::fs::write(first.join("summary.json"), old.to_string()).unwrap();
    let out = urdraw(&[
        "draw", "t", "--method", "ik", "--resume", resume, "--out", second_s,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not record what it planned"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_run_killed_midway_leaves_a_record_whose_every_line_parses() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args([
            "draw",
            "t",
            "--method",
            "jt",
            "--realtime",
            "--out",
            d.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it (SIGKILL) once the bar is drawn.
    let log = d.join("jt").join("run.jsonl");
    let deadline = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("\"name\":\"end\"")
    {
        assert!(Instant::now() < deadline, "the bar was not drawn in time");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    let _ = child.wait();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.ends_with('\n'), "a torn last line");
    for (i, line) in text.lines().enumerate() {
        serde_json::from_str::<Value>(line).unwrap_or_else(|e| panic!("line {}: {e}", i + 1));
    }
    // summary.json was written before anything moved: it says what was planned.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["fingerprint"]["task"], "t");
    assert_eq!(summary["runs"].as_array().map(Vec::len), Some(0));
    let _ = std::fs::remove_dir_all(&d);
}
