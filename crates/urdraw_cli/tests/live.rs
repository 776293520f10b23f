//! `--live`: the live view in real headless Chromium, driven over the DevTools protocol
//! (playwright-core, tests/browser/live.cjs), in a network namespace with only loopback.

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

use crate::draw::read_jsonl;
use crate::support::urdraw;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// What the browser test needs, each checked with a message naming what installs it.
fn prerequisites() -> (PathBuf, PathBuf) {
    let chromium = crate::report::chromium();
    let modules = repo().join("target/browser-test/node_modules");
    assert!(
        modules.join("playwright-core").exists(),
        "{} has no playwright-core: ./scripts/test installs it (npm ci in target/browser-test)",
        modules.display()
    );
    for (tool, what) in [
        ("node", "Node.js"),
        ("unshare", "util-linux"),
        ("ip", "iproute2"),
    ] {
        let found = Command::new("sh")
            .arg("-c")
            .arg(format!("command -v {tool}"))
            .output()
            .is_ok_and(|o| o.status.success());
        assert!(found, "`{tool}` is missing: install {what}");
    }
    let isolated = Command::new("unshare")
        .args(["-n", "true"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        isolated,
        "`unshare -n` cannot make a network namespace here (it needs root or CAP_SYS_ADMIN): the live view's browser test runs Chromium with no network but loopback"
    );
    (chromium, modules)
}

/// Runs `tests/browser/SCRIPT URDRAW ARG CHROMIUM` with Node.js in a network namespace that
/// has only loopback (urdraw, Chromium and any client all inside it); its last line, as JSON.
fn in_browser(
    script: &str,
    arg: &std::path::Path,
    chromium: &std::path::Path,
    modules: &std::path::Path,
) -> Value {
    let script = repo().join("crates/urdraw_cli/tests/browser").join(script);
    let output = Command::new("unshare")
        .args([
            "-n",
            "sh",
            "-c",
            "ip link set lo up && exec node \"$@\"",
            "sh",
        ])
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_urdraw"))
        .arg(arg)
        .arg(chromium)
        .env("NODE_PATH", modules)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let result: Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!(
                "no result from {}: {stdout}\n{}",
                script.display(),
                String::from_utf8_lossy(&output.stderr)
            )
        });
    assert!(result.get("error").is_none(), "{result:#}");
    result
}

/// `report --serve` shows a finished run in the same page and scrubs it: dragging the time
/// slider back shows less ink and moves the arm, play advances.
#[test]
fn report_serve_shows_a_finished_run_and_scrubs_it() {
    let _machine = crate::shared();
    let (chromium, modules) = prerequisites();
    let dir = crate::support::TempDir::new("replay");
    let _ = std::fs::remove_dir_all(&dir);
    let o = urdraw(&[
        "draw",
        "t",
        "--method",
        "rr",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = in_browser("replay.cjs", &dir, &chromium, &modules);
    let frames = r["frames"].as_u64().unwrap();
    assert!(frames > 100, "{r:#}");
    let (late, early) = (&r["late"], &r["early"]);
    assert!(late["shown"].as_u64() > early["shown"].as_u64(), "{r:#}");
    assert!(late["ink"].as_u64() > early["ink"].as_u64(), "{r:#}");
    assert!(early["ink"].as_u64().unwrap() > 0, "{r:#}");
    assert_ne!(late["pen"], early["pen"], "the arm moved with the slider");
    assert!(r["played"].as_u64() > early["shown"].as_u64(), "{r:#}");
    assert_eq!(r["state"], "finished");
    assert_eq!(r["stop_hidden"], true, "a finished run has no STOP");
    assert_eq!(r["problems"], serde_json::json!([]), "{r:#}");
    // A page of another site may not POST (stop, jog); the page's own origin may.
    let mut server = Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["report", dir.to_str().unwrap(), "--serve", "127.0.0.1:0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(server.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    let addr = line
        .trim()
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let ask = |head: &str| {
        use std::io::{Read, Write};
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        s.write_all(head.as_bytes()).unwrap();
        let mut reply = String::new();
        let _ = s.read_to_string(&mut reply);
        reply.lines().next().unwrap_or("").to_string()
    };
    let foreign = ask(&format!(
        "POST /stop HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://evil.example\r\n\r\n"
    ));
    let own = ask(&format!(
        "POST /stop HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://{addr}\r\n\r\n"
    ));
    let page = ask(&format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n"));
    let _ = server.kill();
    let _ = server.wait();
    assert!(foreign.contains("403"), "{foreign}");
    assert!(own.contains("200"), "{own}");
    assert!(page.contains("200"), "{page}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Draws the T on the real-time simulator with `--live`, watched by Chromium in a network
/// namespace that has only loopback: frames arrive and are rendered, the ink grows, a
/// reload resumes the stream with the ink so far, and a real click on STOP ends the run
/// with exit 1 within 100 ms, its log ending "stopped by user" with no command after the
/// click. Then `--resume` finishes the drawing.
#[test]
fn the_live_view_renders_resumes_after_a_reload_and_its_stop_ends_the_run() {
    let _machine = crate::alone();
    let (chromium, modules) = prerequisites();
    let dir = crate::support::TempDir::new("live");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run");
    let result = in_browser("live.cjs", &out, &chromium, &modules);
    eprintln!("live view: {result}");
    // Frames arrived and were rendered; the canvas shows the scene.
    let lit = result["pixels"]["lit"].as_f64().unwrap();
    let total = result["pixels"]["total"].as_f64().unwrap();
    assert!(lit > 0.02 * total, "{lit} of {total} pixels lit");
    assert!(result["rendered"].as_u64().unwrap() >= 5, "{result:#}");
    // The simulator models the surface the plan implies: the contact force is charted, the
    // pen pressed 1 mm into the 0.5 N/mm spring while it draws.
    assert_eq!(result["force_panel_shown"], true, "{result:#}");
    let force = result["max_force"].as_f64().unwrap_or(0.0);
    assert!((0.2..=1.0).contains(&force), "{result:#}");
    // The ink grows between two reads.
    assert!(
        result["ink_second"].as_u64() > result["ink_first"].as_u64(),
        "{result:#}"
    );
    // A second page at the same time gets frames, and the ink drawn before it came.
    assert!(
        result["second_page_frames"].as_u64().unwrap() >= 5,
        "{result:#}"
    );
    assert!(
        result["second_page_ink"].as_u64().unwrap() > 0,
        "{result:#}"
    );
    // After a reload: a new stream, frames again, the ink so far.
    assert!(result["reload_ms"].as_u64().unwrap() < 5000, "{result:#}");
    assert!(
        result["ink_after_reload"].as_u64() >= result["ink_before_reload"].as_u64(),
        "{result:#}"
    );
    assert_eq!(result["running_before_stop"], true, "{result:#}");
    // STOP: urdraw ends the run within 100 ms of the click reaching the page (by the end
    // event's own time: a busy machine can keep the page from showing it for longer, 289 ms
    // once against 105 ms to urdraw's exit), the page shows the end within a second, and the
    // process exits 1 once its record and report are written.
    assert_eq!(result["exit_code"], 1, "{result:#}");
    let sent = result["end_sent_after_click_ms"]
        .as_i64()
        .unwrap_or_else(|| panic!("the end event carries no time: {result:#}"));
    assert!(
        sent < 100,
        "urdraw ended the run {sent} ms after the click reached the page (the test's click took {} ms to get there)",
        result["click_dispatch_ms"]
    );
    let ended = result["end_event_after_click_ms"]
        .as_u64()
        .unwrap_or_else(|| panic!("the page saw no end of the run: {result:#}"));
    assert!(
        ended < 1000,
        "the page showed the end {ended} ms after the click"
    );
    let after = result["exit_after_click_ms"].as_u64().unwrap();
    assert!(after < 1000, "urdraw exited {after} ms after the click");
    assert!(
        result["stderr"]
            .as_str()
            .unwrap()
            .contains("stopped by user"),
        "{result:#}"
    );
    // No console errors, no request beyond urdraw's page.
    assert_eq!(result["problems"], serde_json::json!([]), "{result:#}");
    assert_eq!(
        result["foreign_requests"],
        serde_json::json!([]),
        "{result:#}"
    );
    // run.jsonl ends with the stop: no command after it; and none long after the click —
    // the page's last frame before the click was at robot time `clicked_t` (frames come at
    // 60 Hz, and a loaded browser shows them late: 0.3 s of slack), and urdraw exited within
    // 100 ms of the click (above), which bounds the rest.
    let events = read_jsonl(&out.join("rr").join("run.jsonl"));
    let last = events.last().unwrap();
    assert_eq!(last["event"], "error");
    assert!(
        last["message"]
            .as_str()
            .unwrap()
            .contains("stopped by user"),
        "{last}"
    );
    let stopped_t = last["t"].as_f64().unwrap();
    let commands: Vec<f64> = events
        .iter()
        .filter(|e| e["event"] == "command")
        .map(|e| e["t"].as_f64().unwrap())
        .collect();
    assert!(
        commands.iter().all(|t| *t <= stopped_t),
        "a command after the stop at {stopped_t} s"
    );
    let clicked_t = result["last_frame_t"].as_f64().unwrap();
    let late = commands.iter().filter(|t| **t > clicked_t + 0.3).count();
    assert_eq!(
        late, 0,
        "{late} commands more than 0.3 s after the click (robot time {clicked_t} s)"
    );
    // The stopped run resumes and finishes.
    let finished = dir.join("finished");
    let o = urdraw(&[
        "draw",
        "t",
        "--method",
        "rr",
        "--speed-limit",
        "0.4",
        "--tcp-speed-limit",
        "0.01",
        "--resume",
        out.to_str().unwrap(),
        "--out",
        finished.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The live page's board panel while `draw text` draws, in Chromium: the ink on it grows,
/// every pixel of it is within 1 mm (at the panel's scale) of the strokes `urdraw paths`
/// plans, the panel draws the board at a readable scale, and the 3-D view starts with the
/// arm's base and the board in view.
#[test]
fn the_live_board_panel_shows_the_ink_where_the_strokes_are_planned_each_pen_in_its_colour() {
    let _machine = crate::alone();
    let (chromium, modules) = prerequisites();
    let dir = crate::support::TempDir::new("live-board");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let result = in_browser("board.cjs", &dir, &chromium, &modules);
    eprintln!("board panel: {result}");
    let (first, second) = (
        result["ink_pixels_first"].as_u64().unwrap(),
        result["ink_pixels_second"].as_u64().unwrap(),
    );
    assert!(first > 0 && second > first, "{result:#}");
    let off = result["max_ink_distance_mm"].as_f64().unwrap();
    assert!(
        off <= 1.0,
        "ink {off:.2} mm from the planned strokes: {result:#}"
    );
    // A 100 mm board in a 1400 × 900 window: at least 4 px a millimetre.
    assert!(result["px_per_mm"].as_f64().unwrap() >= 4.0, "{result:#}");
    assert_eq!(result["framed"], true, "{result:#}");
    assert_eq!(result["problems"], serde_json::json!([]), "{result:#}");
    // Three pens: each one's ink in its colour, where its strokes are planned.
    let pens = result["pens"].as_array().unwrap();
    assert_eq!(pens.len(), 3, "{result:#}");
    for pen in pens {
        assert!(pen["pixels"].as_u64().unwrap() > 100, "{pen}");
        assert!(pen["max_distance_mm"].as_f64().unwrap() <= 1.0, "{pen}");
    }
}

/// `--live` refuses an address it cannot listen on before anything moves, and a bad one
/// when the flags are read.
#[test]
fn live_refuses_a_bad_address() {
    let _machine = crate::shared();
    let o = urdraw(&["draw", "t", "--live", "no-such-host.invalid:80"]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("no-such-host.invalid:80"), "{stderr}");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = listener.local_addr().unwrap().to_string();
    let dir = crate::support::TempDir::new("live-taken");
    let o = urdraw(&[
        "draw",
        "t",
        "--method",
        "ik",
        "--live",
        &taken,
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains(&format!("--live {taken}: cannot listen there")),
        "{stderr}"
    );
    assert!(
        !dir.join("ik").join("run.jsonl").exists(),
        "nothing ran: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sim-server --pendant`, driven in Chromium and read back with ur-rtde (all in a network
/// namespace with only loopback): held J1+ moves the arm and letting go stops it within
/// 250 ms; a jog whose heartbeats stop without a release stops within the dead-man's 200 ms
/// (plus the ramp); the e-stop button gives ur-rtde safety mode 7; release, power on and
/// brake release recover.
#[test]
fn the_pendant_jogs_with_a_dead_man_and_its_emergency_stop_reaches_ur_rtde() {
    let _machine = crate::alone();
    let (chromium, modules) = prerequisites();
    let python = crate::sim_server::python();
    let r = in_browser("pendant.cjs", &python, &chromium, &modules);
    let at = |key: &str| r["actions"][key].as_f64().unwrap();
    let samples: Vec<&Value> = r["samples"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s.get("t").is_some())
        .collect();
    let t = |s: &Value| s["t"].as_f64().unwrap();
    let q = |s: &Value, i: usize| s["q"][i].as_f64().unwrap();
    let moving = |s: &Value| {
        s["qd"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v.as_f64().unwrap().abs() > 1e-9)
    };
    let nearest = |time: f64| {
        *samples
            .iter()
            .min_by(|a, b| (t(a) - time).abs().total_cmp(&(t(b) - time).abs()))
            .unwrap()
    };
    // The jog moved joint 1 (0.3 rad/s for 0.8 s, less the ramps) and nothing else.
    let (down, up) = (nearest(at("jog_down")), nearest(at("jog_up") + 300.0));
    let moved = q(up, 0) - q(down, 0);
    // At most 0.3 rad/s while held: the press and the release reach the controller some
    // milliseconds after the page's clock says (more on a loaded machine), the ramps take
    // 75 ms each way.
    let held_secs = (at("jog_up") - at("jog_down")) / 1e3;
    assert!(
        moved > 0.1 && moved < 0.3 * (held_secs + 0.3),
        "J1 moved {moved} rad, held {held_secs} s at 0.3 rad/s"
    );
    let fastest = samples
        .iter()
        .map(|s| s["qd"][0].as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(fastest <= 0.3 + 1e-9, "J1 at {fastest} rad/s");
    for i in 1..6 {
        assert!(
            (q(up, i) - q(down, i)).abs() < 1e-9,
            "joint {} moved",
            i + 1
        );
    }
    // Letting go stopped it within 250 ms.
    let last_moving = samples
        .iter()
        .filter(|s| t(s) > at("jog_up") && t(s) < at("estop") && moving(s))
        .map(|s| t(s) - at("jog_up"))
        .fold(0.0, f64::max);
    assert!(
        last_moving < 250.0,
        "still moving {last_moving} ms after letting go"
    );
    // A lone jog (no heartbeat after it) stops within the dead-man, 200 ms, and the ramp.
    let lone: Vec<f64> = samples
        .iter()
        .filter(|s| t(s) > at("lone_jog") && moving(s))
        .map(|s| t(s) - at("lone_jog"))
        .collect();
    assert!(!lone.is_empty(), "the lone jog did not move the arm");
    let stopped_after = lone.iter().copied().fold(0.0, f64::max);
    assert!(stopped_after < 350.0, "a lone jog ran {stopped_after} ms");
    // E-stop: ur-rtde reads safety mode 7; after release and power on, normal and running.
    assert!(
        samples
            .iter()
            .any(|s| t(s) > at("estop") && t(s) < at("release") && s["safety"] == 7),
        "ur-rtde never read safety mode 7 after the e-stop"
    );
    let end = nearest(at("end"));
    assert_eq!(end["safety"], 1, "{end}");
    assert_eq!(end["robot"], 7, "{end}");
    assert_eq!(r["page_robot_mode"], "RUNNING");
    assert_eq!(r["problems"], serde_json::json!([]), "{r:#}");
}
