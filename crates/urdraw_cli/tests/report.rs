//! The HTML report end to end, in a real browser: Debian's Chromium, headless (the test
//! command installs it).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::urdraw;

pub fn chromium() -> PathBuf {
    let path = PathBuf::from(
        std::env::var("URDRAW_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into()),
    );
    assert!(
        path.exists(),
        "{} is missing: ./scripts/test installs Debian's chromium",
        path.display()
    );
    path
}

/// Runs headless Chromium on `url` with `args`; returns (stdout, console lines about the page).
fn browse(url: &str, args: &[&str], profile: &Path) -> (String, Vec<String>) {
    let out = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .output()
        .expect("run chromium");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let console = stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE") && l.contains(".html"))
        .map(str::to_string)
        .collect();
    (String::from_utf8_lossy(&out.stdout).to_string(), console)
}

#[test]
fn the_t_report_opens_in_chromium_without_errors_and_animates() {
    let _machine = crate::shared();
    let dir = crate::support::TempDir::new("report");
    let _ = std::fs::remove_dir_all(&dir);
    let out = urdraw(&[
        "draw",
        "t",
        "--method",
        "all",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = dir.join("report.html");
    let html = std::fs::read_to_string(&report).unwrap();
    // Rebuilt from the saved run: byte-identical.
    let again = dir.join("again.html");
    let o = urdraw(&[
        "report",
        dir.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&again).unwrap(),
        html,
        "urdraw report must rebuild the same page"
    );
    for m in ["ik", "rr", "jt"] {
        assert!(
            html.contains(&format!("id=\"drawing-{m}\""))
                && html.contains(&format!("id=\"arm-{m}\""))
        );
    }
    let url = format!("file://{}#play", report.display());
    let profile = dir.join("chromium-profile");
    // The script ran to the end, the animation advanced, and nothing was logged.
    let (dom, console) = browse(
        &url,
        &["--virtual-time-budget=3000", "--dump-dom"],
        &profile,
    );
    assert!(
        console.is_empty(),
        "JavaScript console messages: {console:?}"
    );
    assert!(
        dom.contains("data-ready=\"yes\""),
        "the report's script did not finish"
    );
    let frames: Vec<usize> = dom
        .match_indices("data-frame=\"")
        .filter_map(|(i, m)| dom[i + m.len()..].split('"').next()?.parse().ok())
        .collect();
    assert_eq!(frames.len(), 3, "one animated arm per method: {frames:?}");
    assert!(
        frames.iter().all(|&f| f > 0),
        "the animation did not advance: frames {frames:?}"
    );
    // A screenshot: the drawing panel at the top shows the T in ink.
    let shot = dir.join("shot.png");
    let (_, console) = browse(
        &format!("file://{}", report.display()),
        &[
            "--window-size=1400,1000",
            &format!("--screenshot={}", shot.display()),
        ],
        &profile,
    );
    assert!(console.is_empty(), "{console:?}");
    let img = image::open(&shot).expect("screenshot").to_rgb8();
    // The ink colour is #123 (17, 34, 51): count such pixels in the first panel's area.
    let ink = img
        .enumerate_pixels()
        .filter(|(x, y, _)| *x < 700 && *y < 800)
        .filter(|(_, _, p)| p[0] < 70 && p[1] < 80 && p[2] < 100 && p[2] > p[0])
        .count();
    assert!(ink > 300, "the drawing panel shows no T: {ink} ink pixels");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A grid of 2,025 dots, 1000 × 1000 pixels: a picture of about 2,000 strokes.
fn write_dots(path: &Path) {
    image::GrayImage::from_fn(1000, 1000, |x, y| {
        let (cx, cy) = ((x / 22 * 22 + 11) as f64, (y / 22 * 22 + 11) as f64);
        let r = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
        image::Luma([if r < 6.0 { 30 } else { 230 }])
    })
    .save(path)
    .unwrap();
}

#[test]
fn a_two_thousand_stroke_report_stays_under_five_megabytes() {
    let _machine = crate::shared();
    let dir = crate::support::TempDir::new("report-dots");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("dots.png");
    write_dots(&png);
    let report = dir.join("dots.html");
    let out = urdraw(&[
        "draw",
        "image",
        png.to_str().unwrap(),
        "--method",
        "ik",
        "--report",
        report.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let strokes = summary["drawing"]["strokes"].as_u64().unwrap();
    assert!(strokes >= 2000, "{strokes} strokes");
    let size = std::fs::metadata(&report).unwrap().len();
    assert!(
        size < 5_000_000,
        "report of {strokes} strokes is {size} bytes"
    );
    let (dom, console) = browse(
        &format!("file://{}", report.display()),
        &["--virtual-time-budget=2000", "--dump-dom"],
        &dir.join("profile"),
    );
    assert!(console.is_empty(), "{console:?}");
    assert!(dom.contains("data-ready=\"yes\""));
    let _ = std::fs::remove_dir_all(&dir);
}
