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

/// A drawing of three pens stopped (SIGTERM) while the arm holds for the second, then
/// resumed: the first run drew the first pen's paths alone, the resumed one the others,
/// with both changes, each in its colour.
#[test]
fn a_drawing_of_several_pens_stopped_at_a_pen_change_resumes_there() {
    use crate::drawings::{assert_same_lines, ink_of, three_pens};
    let _machine = crate::shared();
    let d = crate::support::out_dir("resume-pens");
    let (svg, by_pen) = three_pens(&d);
    let svg = svg.as_str();
    let first = d.join("first");
    let mut child = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["draw", "svg", svg, "--method", "ik", "--realtime"])
        .args(["--pen-change-wait-s", "60", "--quiet", "--out"])
        .arg(&first)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let log = first.join("ik").join("run.jsonl");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("pen 2 of 3 (#d62728): change the pen")
    {
        assert!(
            Instant::now() < deadline,
            "the first pen was not drawn within 60 s"
        );
        assert!(child.try_wait().unwrap().is_none(), "urdraw exited early");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_lines(
        &ink_of(&first, "ik", "#1f77b4"),
        &by_pen[0],
        0.2,
        "first run, blue",
    );
    assert!(
        ink_of(&first, "ik", "#d62728").is_empty() && ink_of(&first, "ik", "#2ca02c").is_empty()
    );
    let second = d.join("second");
    let out = urdraw(&[
        "draw",
        "svg",
        svg,
        "--method",
        "ik",
        "--pen-change-wait-s",
        "0",
        "--quiet",
        "--resume",
        first.to_str().unwrap(),
        "--out",
        second.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let events = std::fs::read_to_string(second.join("ik/run.jsonl")).unwrap();
    let pens: Vec<(u64, bool)> = events
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| e["event"] == "pen")
        .map(|e| (e["pen"].as_u64().unwrap(), e["change"].as_bool().unwrap()))
        .collect();
    assert_eq!(
        pens,
        [(1, true), (2, true)],
        "the red pen's change, then green's"
    );
    assert!(
        ink_of(&second, "ik", "#1f77b4").is_empty(),
        "blue drawn again"
    );
    assert_same_lines(
        &ink_of(&second, "ik", "#d62728"),
        &by_pen[1],
        0.2,
        "resumed, red",
    );
    assert_same_lines(
        &ink_of(&second, "ik", "#2ca02c"),
        &by_pen[2],
        0.2,
        "resumed, green",
    );
    let _ = std::fs::remove_dir_all(&d);
}
