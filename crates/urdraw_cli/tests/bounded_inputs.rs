//! No input exhausts the machine or hangs silently: bad values, huge pictures and SVGs, batch
//! input, corrupt run records — each one line, within memory and time bounds.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::support::urdraw;

/// Runs urdraw under `ulimit -v 2000000` (2 GB of address space), killed after 20 s; returns
/// the exit code (`None`: killed) and stderr.
fn bounded(args: &[&str], stdout: Stdio) -> (Option<i32>, String) {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_urdraw"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = std::io::Read::read_to_string(&mut BufReader::new(stderr), &mut text);
        text
    });
    let deadline = Instant::now() + Duration::from_secs(20);
    let code = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    (code, reader.join().unwrap())
}

/// A PNG that says it is `width` × `height` pixels (its IHDR), with a token of data: what a
/// decompression bomb looks like before it is decoded.
fn png_header_only(path: &Path, width: u32, height: u32) {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let chunk = |kind: &[u8], data: &[u8]| {
        let mut out = (data.len() as u32).to_be_bytes().to_vec();
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc(&body).to_be_bytes());
        out
    };
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]); // 8-bit grey
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    png.extend(chunk(
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    ));
    png.extend(chunk(b"IEND", &[]));
    std::fs::write(path, png).unwrap();
}

#[test]
fn bad_inputs_end_with_one_line_within_the_memory_and_time_bounds() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("bounds");
    let p = |name: &str| d.join(name).to_str().unwrap().to_string();
    // Inputs: a small picture, a picture that claims 20000 × 20000, an SVG path of a million
    // segments, spline points, 100,000 characters of text.
    image::GrayImage::from_fn(40, 40, |x, _| image::Luma([if x < 20 { 0 } else { 255 }]))
        .save(p("ok.png"))
        .unwrap();
    png_header_only(&d.join("bomb.png"), 20_000, 20_000);
    let mut svg = String::from(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 1000 1000\"><path fill=\"none\" stroke=\"black\" d=\"M0 0",
    );
    for i in 0..1_000_000 {
        svg.push_str(if i % 2 == 0 { " L1 1" } else { " L0 0" });
    }
    svg.push_str("\"/></svg>");
    std::fs::write(p("big.svg"), svg).unwrap();
    // 620 bytes that usvg would expand to 10^8 segments: nine levels of ten <use>s of the
    // level below.
    let mut bomb = String::from(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" xmlns:xlink=\"http://www.w3.org/1999/xlink\"><defs><path id=\"l0\" d=\"M0 0 L1 1\" stroke=\"black\"/>",
    );
    for level in 1..=8 {
        bomb.push_str(&format!("<g id=\"l{level}\">"));
        for _ in 0..10 {
            bomb.push_str(&format!("<use xlink:href=\"#l{}\"/>", level - 1));
        }
        bomb.push_str("</g>");
    }
    bomb.push_str("</defs><use xlink:href=\"#l8\"/></svg>");
    std::fs::write(p("use-bomb.svg"), bomb).unwrap();
    std::fs::write(
        p("pts.txt"),
        "0.40,0.10,0.10\n0.45,0.15,0.10\n0.50,0.10,0.10\n0.55,0.15,0.10\n",
    )
    .unwrap();
    let long_text = "A".repeat(100_000);
    let (ok_png, bomb_png, big_svg, pts) = (p("ok.png"), p("bomb.png"), p("big.svg"), p("pts.txt"));
    let use_bomb = p("use-bomb.svg");
    let out = p("run");
    let cases: Vec<(Vec<&str>, i32, &str)> = vec![
        (
            vec![
                "draw",
                "t",
                "--motion",
                "straight",
                "--target-spacing-mm",
                "1e-12",
            ],
            2,
            "--target-spacing-mm",
        ),
        (vec!["draw", "t", "--lift-mm", "1e308"], 2, "1e308"),
        (vec!["draw", "t", "--settle", "1e9"], 2, "--settle"),
        (
            vec!["draw", "t", "--speed-limit", "1e-300"],
            2,
            "--speed-limit",
        ),
        (
            vec!["draw", "t", "--speed-limit", "1e-6"],
            2,
            "--speed-limit",
        ),
        (
            vec!["draw", "t", "--tcp-speed-limit", "1e-300"],
            2,
            "--tcp-speed-limit",
        ),
        (
            vec!["draw", "t", "--accel-limit", "1e-300"],
            2,
            "--accel-limit",
        ),
        (
            vec!["draw", "t", "--tcp-accel-limit", "1e308"],
            2,
            "--tcp-accel-limit",
        ),
        (
            vec!["draw", "t", "--corner-tolerance-mm", "1e-12"],
            2,
            "--corner-tolerance-mm",
        ),
        (
            vec!["draw", "t", "--max-iterations", "18446744073709551615"],
            2,
            "--max-iterations",
        ),
        (
            vec!["paths", "image", &ok_png, "--size-mm", "1e308,1e308"],
            2,
            "--size-mm",
        ),
        (
            vec!["draw", "image", &ok_png, "--pen-up-mm", "1e308"],
            2,
            "--pen-up-mm",
        ),
        (vec!["draw", "image", &bomb_png], 2, "20000 × 20000"),
        (vec!["draw", "svg", &big_svg], 2, "--max-segments"),
        (vec!["draw", "svg", &use_bomb], 2, "<use>"),
        // The pauses count: 14 waypoints of a 60 s settle are over 10 minutes.
        (
            vec![
                "draw",
                "text",
                "HI",
                "--settle",
                "60",
                "--max-duration-s",
                "600",
            ],
            1,
            "--max-duration-s",
        ),
        (
            vec!["draw", "svg", &big_svg, "--tolerance-mm", "1e-9"],
            2,
            "--tolerance-mm",
        ),
        (
            vec!["draw", "spline", "--points", &pts, "--samples", "100000000"],
            2,
            "--max-samples",
        ),
        (
            vec!["draw", "spline", "--points", &pts, "--spacing", "1e-9"],
            2,
            "--spacing",
        ),
        (vec!["draw", "text", &long_text], 2, "--max-glyphs"),
        (
            vec!["draw", "text", "HI", "--height-mm", "1e308"],
            2,
            "--height-mm",
        ),
        // A plan longer than the duration budget is refused before anything moves.
        (
            vec!["draw", "t", "--max-duration-s", "1", "--out", &out],
            1,
            "--max-duration-s",
        ),
    ];
    for (args, code, needle) in &cases {
        let (got, stderr) = bounded(args, Stdio::null());
        let shown: Vec<&str> = args
            .iter()
            .map(|a| if a.len() > 40 { "…" } else { a })
            .collect();
        assert_eq!(got, Some(*code), "{shown:?}: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{shown:?}: not one line: {stderr}");
        assert!(
            lines[0].starts_with("urdraw: error: "),
            "{shown:?}: {stderr}"
        );
        assert!(
            lines[0].contains(needle),
            "{shown:?}: does not name {needle}: {stderr}"
        );
        assert!(lines[0].len() < 400, "{shown:?}: {stderr}");
        assert!(!stderr.contains("panicked") && !stderr.contains("backtrace"));
    }
    // The refused plan sent nothing: no run log was opened.
    assert!(!d.join("run").join("ik").exists());
    // Output that cannot be written is an error, not a panic: exit 2, one line.
    for args in [
        vec!["draw", "t", "--method", "ik"],
        vec!["draw", "t", "--method", "ik", "--json"],
        vec!["draw", "t", "--dry-run"],
        vec!["paths", "text", "HI"],
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let (got, stderr) = bounded(&args, Stdio::from(full));
        assert_eq!(got, Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("cannot write to stdout"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    // A stderr that cannot be written is no panic either: the message is dropped, the exit
    // status stands.
    for (args, code) in [
        (vec!["draw", "t", "--speed-limit", "-1"], 2),
        (vec!["fk", "0", "0", "0", "0", "0", "9"], 0),
        (vec!["draw", "t", "--method", "ik"], 0),
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let status = Command::new(env!("CARGO_BIN_EXE_urdraw"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(full)
            .status()
            .unwrap();
        assert_eq!(
            status.code(),
            Some(code),
            "{args:?} with stderr on /dev/full"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn batch_answers_each_line_as_it_is_read_and_goes_on_past_a_bad_one() {
    let _machine = crate::shared();
    let mut child = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["fk", "--batch"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // stdin stays open: the answer comes anyway.
    stdin.write_all(b"{\"q\":[0,0,0,0,0,0]}\n").unwrap();
    stdin.flush().unwrap();
    let answer = rx
        .recv_timeout(Duration::from_secs(10))
        .expect("no answer before stdin closed");
    let v: Value = serde_json::from_str(&answer).unwrap();
    assert!(v["xyz_m"].is_array(), "{answer}");
    // A line that is not UTF-8 gets an error line, and the batch goes on.
    stdin
        .write_all(b"\xff\xfe\n{\"q\":[0,0,0,0,0,0]}\n")
        .unwrap();
    stdin.flush().unwrap();
    let error = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    assert!(error.contains("line 2: not UTF-8"), "{error}");
    let again = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    assert_eq!(again, answer);
    // A line without end (2 MiB before its newline) is refused whole, in bounded memory.
    stdin.write_all(&vec![b'7'; 2 << 20]).unwrap();
    stdin.write_all(b"\n{\"q\":[0,0,0,0,0,0]}\n").unwrap();
    stdin.flush().unwrap();
    let long = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    assert!(long.contains("line 4: longer than"), "{long}");
    assert_eq!(rx.recv_timeout(Duration::from_secs(10)).unwrap(), answer);
    drop(stdin);
    assert_eq!(child.wait().unwrap().code(), Some(2));
}

#[test]
fn report_refuses_a_corrupt_run_naming_file_and_line() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("report");
    let run = d.join("run");
    let out = urdraw(&[
        "draw",
        "t",
        "--method",
        "ik",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let log = run.join("ik").join("run.jsonl");
    let good = std::fs::read_to_string(&log).unwrap();
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    let first_state = good
        .lines()
        .position(|l| l.contains("\"event\":\"state\""))
        .unwrap()
        + 1;
    for (what, events, summary_text, needle) in [
        (
            "two joints",
            good.replacen("\"q\":[2.7498,", "\"q\":[", 1).replacen(
                ",-1.0955,1.668,0.9983,1.5708,",
                ",",
                1,
            ),
            summary.clone(),
            "run.jsonl, line",
        ),
        (
            "1e308",
            good.replacen("\"q\":[2.7498,", "\"q\":[1e308,", 1),
            summary.clone(),
            "is not a joint angle",
        ),
        ("empty", String::new(), summary.clone(), "empty"),
        (
            "no sections",
            good.clone(),
            "{\"task\":\"t\"}".to_string(),
            "summary.json",
        ),
    ] {
        std::fs::write(&log, &events).unwrap();
        std::fs::write(run.join("summary.json"), &summary_text).unwrap();
        let out = urdraw(&[
            "report",
            run.to_str().unwrap(),
            "--out",
            d.join("r.html").to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        assert!(stderr.contains(needle), "{what}: {stderr}");
        if what == "1e308" {
            assert!(
                stderr.contains(&format!("line {first_state}")),
                "{what}: {stderr}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
