use std::path::{Path, PathBuf};

use urdraw_record::{RunEvent, RunLog, RunStatusName, load, read_events, to_pretty_json};

/// The fixtures: `urdraw draw t --method ik --out t-ik` and
/// `urdraw draw svg shapes.svg --method ik --out svg-ik`, written by urdraw at a0db288, before
/// the record crate (see fixtures/README.md).
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

#[test]
fn old_run_directories_load_and_write_back_byte_identical() {
    for name in ["t-ik", "svg-ik"] {
        let dir = fixture(name);
        let run = load(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        let summary_text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        assert_eq!(
            format!("{}\n", to_pretty_json(&run.summary)),
            summary_text,
            "{name}: summary.json written back differs"
        );
        assert_eq!(run.methods.len(), 1);
        let log = &run.methods[0];
        assert_eq!(log.method, "ik");
        let path = dir.join("ik").join("run.jsonl");
        let text = std::fs::read_to_string(&path).unwrap();
        let out =
            std::env::temp_dir().join(format!("urdraw-record-{name}-{}.jsonl", std::process::id()));
        let mut writer = RunLog::create(&out, false).unwrap();
        // Every event (`load` leaves the commands out: a report does not read them).
        let all = read_events(&path).unwrap();
        assert!(all.len() > log.events.len(), "{name}: the commands");
        assert!(
            log.events
                .iter()
                .all(|e| !matches!(e, RunEvent::Command { .. }))
        );
        for e in &all {
            writer.record(e.clone());
        }
        writer.finish().unwrap();
        let written = std::fs::read_to_string(&out).unwrap();
        let _ = std::fs::remove_file(&out);
        assert_eq!(written.lines().count(), text.lines().count(), "{name}");
        for (i, (a, b)) in written.lines().zip(text.lines()).enumerate() {
            assert_eq!(
                a,
                b,
                "{name}: run.jsonl line {} written back differs",
                i + 1
            );
        }
        // What the record says about itself.
        let s = &run.summary;
        assert_eq!(s.runs[0].status, RunStatusName::Ok);
        assert!(s.preflight.ok);
        let setup = s.setup.as_ref().expect("a setup");
        assert_eq!(setup.dh_model().unwrap().name(), "ur5");
        assert!(setup.board().is_ok() && setup.tool0_from_tcp().is_ok());
        let reached = urdraw_record::reached_waypoints(&log.events);
        assert_eq!(
            reached.len(),
            s.plan.len(),
            "{name}: every waypoint reached"
        );
        assert!(urdraw_record::last_state(&log.events).is_some());
    }
    let t = load(&fixture("t-ik")).unwrap();
    assert_eq!(t.summary.task, "t");
    assert_eq!(t.summary.waypoints.as_ref().map(Vec::len), Some(6));
    let svg = load(&fixture("svg-ik")).unwrap();
    assert_eq!(svg.summary.task, "svg");
    assert_eq!(svg.summary.drawing.map(|d| d.strokes), Some(2));
}

#[test]
fn a_file_that_is_not_a_run_is_refused_naming_file_and_line() {
    let dir = std::env::temp_dir().join(format!("urdraw-record-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.jsonl");
    for (bad, needle) in [
        (r#"{"event":"state","q":[0,0],"t":0.0}"#, "line 2"),
        (
            r#"{"event":"stat","q":[0,0,0,0,0,0],"t":0.0}"#,
            "unknown variant",
        ),
        (
            r#"{"event":"state","q":[0,0,0,0,0,0],"t":0.0,"extra":1}"#,
            "unknown field",
        ),
        (r#"{"event":"state","q":[0,0,0,0,0,0]}"#, "missing field"),
    ] {
        std::fs::write(
            &path,
            format!("{{\"event\":\"state\",\"q\":[0,0,0,0,0,0],\"t\":0.0}}\n{bad}\n"),
        )
        .unwrap();
        let e = read_events(&path).unwrap_err().to_string();
        assert!(e.contains("run.jsonl, line 2"), "{e}");
        assert!(e.contains(needle), "{bad}: {e}");
    }
    // A last line cut short by a kill is a torn tail, left out; the lines before it load.
    std::fs::write(
        &path,
        "{\"event\":\"state\",\"q\":[0,0,0,0,0,0],\"t\":0.0}\n{\"event\":\"sta",
    )
    .unwrap();
    assert_eq!(read_events(&path).unwrap().len(), 1);
    std::fs::write(dir.join("summary.json"), r#"{"task":"t"}"#).unwrap();
    let e = load(&dir).unwrap_err().to_string();
    assert!(
        e.contains("summary.json") && e.contains("missing field"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    // A state's line as it is written.
    let line = serde_json::to_string(&RunEvent::State {
        t_secs: 0.002,
        q: [0.0, -1.5, 1.0, 0.0, 1.5, 0.25],
        f_n: None,
    })
    .unwrap();
    assert_eq!(
        line,
        r#"{"event":"state","q":[0.0,-1.5,1.0,0.0,1.5,0.25],"t":0.002}"#
    );
    // With a contact force, `f_n` in its alphabetical place.
    let line = serde_json::to_string(&RunEvent::State {
        t_secs: 0.002,
        q: [0.0, -1.5, 1.0, 0.0, 1.5, 0.25],
        f_n: Some(0.5),
    })
    .unwrap();
    assert_eq!(
        line,
        r#"{"event":"state","f_n":0.5,"q":[0.0,-1.5,1.0,0.0,1.5,0.25],"t":0.002}"#
    );
}
