use std::io::Write;
use std::process::{Command, Stdio};

use crate::support::{assert_fails, json_of, urdraw};

use serde_json::Value;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .flat_map(|x| match x {
            Value::Array(a) => a.iter().map(|y| y.as_f64().unwrap()).collect(),
            _ => vec![x.as_f64().unwrap()],
        })
        .collect()
}

const START: [&str; 6] = ["2.7498", "-1.0955", "1.6680", "0.9983", "1.5708", "-1.9626"];

#[test]
fn fk_json_has_the_contract_fields() {
    let _machine = crate::shared();
    let mut args = vec!["fk", "--tcp", "pen", "--json", "--"];
    args.extend(START);
    let v = json_of(&args);
    assert_eq!(v["model"], "ur5");
    assert_eq!(v["frame"], "base");
    assert_eq!(v["tcp"], "pen");
    assert_eq!(numbers(&v["q"]).len(), 6);
    let pose = numbers(&v["pose"]);
    assert_eq!(pose.len(), 16);
    // Pen pointing down at 5 cm: z axis column is (0, 0, -1), height 0.05 m.
    assert!(
        (pose[10] + 1.0).abs() < 1e-6 && (pose[11] - 0.05).abs() < 1e-3,
        "{pose:?}"
    );
    assert_eq!(&pose[12..], &[0.0, 0.0, 0.0, 1.0]);
}

#[test]
fn fk_frames_and_degrees_agree() {
    let _machine = crate::shared();
    let base = json_of(&["fk", "--json", "--", "0.1", "-1", "1", "-1", "1", "1"]);
    let base_link = json_of(&[
        "fk",
        "--json",
        "--frame",
        "base_link",
        "--",
        "0.1",
        "-1",
        "1",
        "-1",
        "1",
        "1",
    ]);
    let (p, q) = (numbers(&base["pose"]), numbers(&base_link["pose"]));
    // base_link = Rz(π)·base: x and y flip.
    assert!((p[3] + q[3]).abs() < 1e-12 && (p[7] + q[7]).abs() < 1e-12);
    assert!((p[11] - q[11]).abs() < 1e-12);
    let deg: Vec<String> = [0.1f64, -1.0, 1.0, -1.0, 1.0, 1.0]
        .iter()
        .map(|r| r.to_degrees().to_string())
        .collect();
    let mut args = vec!["fk", "--json", "--deg", "--"];
    args.extend(deg.iter().map(String::as_str));
    let in_deg = json_of(&args);
    let r = numbers(&in_deg["pose"]);
    assert!(p.iter().zip(&r).all(|(a, b)| (a - b).abs() < 1e-12));
}

#[test]
fn ik_solutions_reproduce_the_pose_through_fk() {
    let _machine = crate::shared();
    let v = json_of(&[
        "ik",
        "--tcp",
        "pen",
        "--json",
        "--xyz",
        "0.1,-0.45,0.05",
        "--rpy",
        "3.14159,0,0",
        "--near",
        "-1.1,-1.5,1.6,-1.6,-1.57,0.5",
    ]);
    let solutions = v["solutions"].as_array().unwrap();
    assert_eq!(solutions.len(), 8);
    assert_eq!(v["selected"], 0);
    assert!(
        solutions[0]["branch"]
            .as_str()
            .unwrap()
            .starts_with("shoulder_")
    );
    for s in solutions {
        let q: Vec<String> = numbers(&s["q"]).iter().map(|x| x.to_string()).collect();
        let mut args = vec!["fk", "--tcp", "pen", "--json", "--"];
        args.extend(q.iter().map(String::as_str));
        let fk = json_of(&args);
        let xyz = numbers(&fk["xyz_m"]);
        assert!(
            (xyz[0] - 0.1).abs() < 1e-9
                && (xyz[1] + 0.45).abs() < 1e-9
                && (xyz[2] - 0.05).abs() < 1e-9,
            "{xyz:?}"
        );
        assert!(s["det_jb"].as_f64().unwrap().is_finite());
    }
    // The nearest solution is first: nearer to --near than any other.
    let near = [-1.1, -1.5, 1.6, -1.6, -1.57, 0.5];
    let dist = |s: &Value| -> f64 {
        numbers(&s["q"])
            .iter()
            .zip(near)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
    };
    assert!(
        solutions
            .iter()
            .all(|s| dist(&solutions[0]) <= dist(s) + 1e-12)
    );
}

#[test]
fn ik_pose_matrix_and_unreachable() {
    let _machine = crate::shared();
    let pose = "1,0,0,0.3, 0,-1,0,0.2, 0,0,-1,0.3, 0,0,0,1";
    let v = json_of(&["ik", "--json", "--pose", pose]);
    assert!(!v["solutions"].as_array().unwrap().is_empty());
    let v = json_of(&["ik", "--json", "--xyz", "3,0,0", "--rpy", "0,0,0"]);
    assert_eq!(v["solutions"].as_array().unwrap().len(), 0);
    assert_eq!(v["reachable"], false);
    assert_fails(
        &["ik", "--pose", "2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1"],
        "not a rigid transform",
    );
    assert_fails(&["ik", "--pose", "1,0,0"], "16 numbers");
}

#[test]
fn jacobian_json_body_and_spatial() {
    let _machine = crate::shared();
    let q = ["0.1", "-1", "1", "-1", "1", "1"];
    let mut args = vec!["jacobian", "--json", "--tcp", "pen", "--"];
    args.extend(q);
    let body = json_of(&args);
    assert_eq!(body["kind"], "body");
    assert_eq!(numbers(&body["jacobian"]).len(), 36);
    let mut args = vec!["jacobian", "--json", "--spatial", "--tcp", "pen", "--"];
    args.extend(q);
    let spatial = json_of(&args);
    assert_eq!(spatial["kind"], "spatial");
    // det is frame- and TCP-independent; manipulability = |det|.
    let (db, ds) = (
        body["det"].as_f64().unwrap(),
        spatial["det"].as_f64().unwrap(),
    );
    assert!((db - ds).abs() < 1e-12);
    assert!((body["manipulability"].as_f64().unwrap() - db.abs()).abs() < 1e-12);
    assert!(body["sigma_min"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let _machine = crate::shared();
    assert_fails(&["fk", "--", "1", "2", "3"], "needs 6 numbers, got 3");
    assert_fails(&["fk", "--", "1", "2", "3", "4", "5", "NaN"], "NaN");
    assert_fails(
        &["fk", "--model", "ur6", "--", "0", "0", "0", "0", "0", "0"],
        "ur6",
    );
    assert_fails(
        &["fk", "--frame", "world", "--", "0", "0", "0", "0", "0", "0"],
        "world",
    );
    assert_fails(
        &["fk", "--tcp", "1,2", "--", "0", "0", "0", "0", "0", "0"],
        "--tcp",
    );
    assert_fails(
        &[
            "fk",
            "--model-file",
            "/nonexistent/x.toml",
            "--",
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
        ],
        "x.toml",
    );
    // A negative number is read as the option's value, and refused by name.
    assert_fails(
        &["draw", "t", "--speed-limit", "-1", "--dry-run"],
        "--speed-limit must be within 0.001–10 rad/s, got -1",
    );
    // servoj's parameters are checked against UR's ranges before anything connects.
    assert_fails(
        &["draw", "t", "--servo-gain", "5", "--dry-run"],
        "--servo-gain must be within 100–2000, got 5",
    );
    // A typo'd TCP name says what --tcp takes.
    assert_fails(
        &["fk", "--tcp", "pem", "--", "0", "0", "0", "0", "0", "0"],
        "--tcp takes tool0, pen, or X,Y,Z",
    );
    // A missing file: its path and the system's reason, once.
    assert_fails(&["draw", "svg", "/nonexistent/x.svg", "--dry-run"], "x.svg");
    let out = urdraw(&["draw", "svg", "/nonexistent/x.svg", "--dry-run"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");
    // clap's "not provided:" line runs into the names it lists.
    assert_fails(&["ik", "--xyz", "0.3,0.1,0.4"], "not provided: --rpy");
}

#[test]
fn model_file_is_used_and_its_errors_name_the_line() {
    let _machine = crate::shared();
    let dir = crate::support::TempDir::new("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("ur5.toml");
    std::fs::write(
        &good,
        "[dh]\na = [0, -0.425, -0.39225, 0, 0, 0]\nd = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]\n\
         alpha = [1.5707963267948966, 0, 0, 1.5707963267948966, -1.5707963267948966, 0]\n",
    )
    .unwrap();
    let from_file = json_of(&[
        "fk",
        "--json",
        "--model-file",
        good.to_str().unwrap(),
        "--",
        "0.1",
        "-1",
        "1",
        "-1",
        "1",
        "1",
    ]);
    let builtin = json_of(&["fk", "--json", "--", "0.1", "-1", "1", "-1", "1", "1"]);
    assert_eq!(from_file["pose"], builtin["pose"]);
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[dh]\na = [0, -0.425, 0, 0, 0, 0]\nd = [0.1, 0]\nalpha = [0,0,0,0,0,0]\n",
    )
    .unwrap();
    assert_fails(
        &[
            "fk",
            "--model-file",
            bad.to_str().unwrap(),
            "--",
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
        ],
        "line 3",
    );
}

#[test]
fn batch_answers_one_line_per_query() {
    let _machine = crate::shared();
    let mut child = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["fk", "--batch", "--tcp", "pen"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = String::new();
    for i in 0..1000 {
        let x = f64::from(i) * 0.001;
        input.push_str(&format!("{{\"cmd\":\"fk\",\"q\":[{x},-1,1,-1,1,1]}}\n"));
    }
    input.push_str("{\"cmd\":\"ik\",\"xyz\":[0.1,-0.45,0.05],\"rpy\":[3.14159,0,0]}\n");
    input.push_str("{\"cmd\":\"jacobian\",\"q\":[0,-1,1,-1,1,1],\"spatial\":true}\n");
    input.push_str("{\"cmd\":\"fk\",\"q\":[1,2]}\n");
    // A blank line gets a blank answer; a misspelt key is an error, not a silent default.
    input.push('\n');
    input.push_str("{\"cmd\":\"jacobian\",\"q\":[0,-1,1,-1,1,1],\"spatail\":true}\n");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let raw: Vec<&str> = text.lines().collect();
    assert_eq!(raw.len(), 1005, "one answer line per input line");
    assert_eq!(raw[1003], "");
    let lines: Vec<Value> = raw
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or(Value::Null))
        .collect();
    assert_eq!(numbers(&lines[0]["pose"]).len(), 16);
    assert_eq!(lines[1000]["solutions"].as_array().unwrap().len(), 8);
    assert_eq!(lines[1001]["kind"], "spatial");
    assert!(lines[1002]["error"].as_str().unwrap().contains("line 1003"));
    assert!(
        lines[1004]["error"]
            .as_str()
            .unwrap()
            .contains("unknown key `spatail`")
    );
    assert_eq!(out.status.code(), Some(2));
}
