//! `urdraw calibrate board` on a surface the planner does not know: the plane read back
//! against the SPEC's own geometry, and drawings on the board file inked as planned (judged
//! by `contact_check.py` from the recorded states, and `motion_check.py` for the limits).

use serde_json::Value;

use crate::support::{out_dir, urdraw};
use crate::surface_contact::{check, default_board, f, summary};

fn vector(v: &Value) -> [f64; 3] {
    let a = crate::support::floats(v);
    [a[0], a[1], a[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `v` turned by `angle` about the unit `axis` (Rodrigues).
fn rotate(v: [f64; 3], axis: [f64; 3], angle: f64) -> [f64; 3] {
    let (c, s) = (angle.cos(), angle.sin());
    let k = axis;
    let cross = [
        k[1] * v[2] - k[2] * v[1],
        k[2] * v[0] - k[0] * v[2],
        k[0] * v[1] - k[1] * v[0],
    ];
    let kv = dot(k, v);
    std::array::from_fn(|i| v[i] * c + cross[i] * s + k[i] * kv * (1.0 - c))
}

/// Runs `calibrate board ARGS --json FILE`, returning the JSON.
fn calibrate(dir: &std::path::Path, args: &[&str]) -> Value {
    let json = dir.join("calibration.json");
    let mut all = vec!["calibrate", "board", "--json", json.to_str().unwrap()];
    all.extend_from_slice(args);
    let out = urdraw(&all);
    assert!(
        out.status.success(),
        "calibrate {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("board touched at"), "{stdout}");
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

/// The largest residual a least-squares plane leaves on `heights` over the grid points
/// `xy` (the normal equations of z = a + b x + c y, solved by Cramer's rule).
fn plane_residual(xy: &[[f64; 2]], heights: &[f64]) -> f64 {
    let n = xy.len() as f64;
    let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut sz, mut sxz, mut syz) = (0.0, 0.0, 0.0);
    for (p, z) in xy.iter().zip(heights) {
        sx += p[0];
        sy += p[1];
        sxx += p[0] * p[0];
        syy += p[1] * p[1];
        sxy += p[0] * p[1];
        sz += z;
        sxz += p[0] * z;
        syz += p[1] * z;
    }
    let m = [[n, sx, sy], [sx, sxx, sxy], [sy, sxy, syy]];
    let rhs = [sz, sxz, syz];
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(m);
    let coefficient = |j: usize| {
        let mut mj = m;
        for i in 0..3 {
            mj[i][j] = rhs[i];
        }
        det3(mj) / d
    };
    let (a, b, c) = (coefficient(0), coefficient(1), coefficient(2));
    xy.iter()
        .zip(heights)
        .map(|(p, z)| (z - (a + b * p[0] + c * p[1])).abs())
        .fold(0.0, f64::max)
}

#[test]
fn nine_touches_read_back_a_tilted_offset_board() {
    let _machine = crate::shared();
    let dir = out_dir("calibrate-plane");
    let (tilt_deg, axis_deg, offset_mm) = (1.0_f64, 30.0_f64, -2.0);
    let spec = format!("offset_mm={offset_mm},tilt_deg={tilt_deg},tilt_axis_deg={axis_deg}");
    let c = calibrate(&dir, &["--surface", &spec]);
    assert_reads_back(&c, tilt_deg, axis_deg, offset_mm, 0.01);
}

/// Over `ur://` against `sim-server --surface …`: the controller's own contact detection
/// (`tool_contact`) touches the same plane; no contact within the probe's depth fails
/// naming the point, the arm back above it.
#[test]
fn calibration_over_ur_uses_the_controllers_contact_detection() {
    let _machine = crate::alone();
    let (tilt_deg, axis_deg, offset_mm) = (1.0_f64, 30.0_f64, -2.0);
    let spec = format!("offset_mm={offset_mm},tilt_deg={tilt_deg},tilt_axis_deg={axis_deg}");
    let server = crate::sim_server::start_at(crate::sim_server::T_START, &["--surface", &spec]);
    let robot = format!("ur://{}", server.host);
    let dir = out_dir("calibrate-ur");
    let c = calibrate(&dir, &["--robot", &robot, "--power-on"]);
    // Each touch is the tick before the contact began: up to one tick of the probe's travel
    // (0.02 mm at 10 mm/s) above the surface.
    assert_reads_back(&c, tilt_deg, axis_deg, offset_mm, 0.05);
    // The probe starts 0.5 mm above the surface the board implies, 2 mm above the true one.
    let out = urdraw(&[
        "calibrate",
        "board",
        "--robot",
        &robot,
        "--probe-depth-mm",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("probe point 1 (0.0, 0.0) mm: no contact within 1.0 mm")
            && stderr.contains("the pen is back above it"),
        "{stderr}"
    );
}

/// `c` (calibrate's JSON) reads back the SPEC's tilt and offset: the normal within 0.05° of
/// the default board's turned by the SPEC, the offset within 0.1 mm, the touches within
/// `flatness_mm` of a plane.
fn assert_reads_back(c: &Value, tilt_deg: f64, axis_deg: f64, offset_mm: f64, flatness_mm: f64) {
    // The true normal: the default board's, turned about the axis in its plane.
    let board: Value = serde_json::from_str(&default_board()).unwrap();
    let (x, y, n0) = (
        vector(&board["x_axis"]),
        vector(&board["y_axis"]),
        vector(&board["normal"]),
    );
    let a = axis_deg.to_radians();
    let axis: [f64; 3] = std::array::from_fn(|i| x[i] * a.cos() + y[i] * a.sin());
    let truth = rotate(n0, axis, tilt_deg.to_radians());
    let normal = vector(&c["normal"]);
    let angle_deg = dot(normal, truth).clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!(
        "calibration: the normal {angle_deg:.5}° from the true one, offset {:.4} mm, flatness {:.4} mm",
        f(c, "offset_mm"),
        f(c, "flatness_mm")
    );
    assert!(
        angle_deg < 0.05,
        "normal {angle_deg}° from the true one: {c}"
    );
    assert!((f(c, "offset_mm") - offset_mm).abs() < 0.1, "{c}");
    assert!((f(c, "tilt_deg") - tilt_deg).abs() < 0.05, "{c}");
    assert!(f(c, "flatness_mm") < flatness_mm, "{c}");
    assert_eq!(c["points"].as_array().unwrap().len(), 9);
}

#[test]
fn a_bowed_board_is_calibrated_then_text_and_svg_on_it_are_inked_at_a_steady_force() {
    let _machine = crate::shared();
    let dir = out_dir("calibrate-bow");
    let (bow_mm, radius_mm) = (1.5, 100.0);
    let spec = format!("offset_mm=-2,tilt_deg=1,tilt_axis_deg=30,bow_mm={bow_mm}");
    let board_file = dir.join("board.toml");
    let c = calibrate(
        &dir,
        &["--surface", &spec, "--out", board_file.to_str().unwrap()],
    );
    // What the bow leaves on the 3 × 3 probe grid over 100 × 100 mm around a fitted plane.
    let grid: Vec<[f64; 2]> = (0..9)
        .map(|k| [50.0 * (k % 3) as f64, 50.0 * (k / 3) as f64])
        .collect();
    let heights: Vec<f64> = grid
        .iter()
        .map(|p| bow_mm * (1.0 - (p[0] * p[0] + p[1] * p[1]) / (radius_mm * radius_mm)))
        .collect();
    let residual = plane_residual(&grid, &heights);
    assert!(
        (f(&c, "flatness_mm") - residual).abs() < 0.15,
        "flatness {} mm, the bow's residual {residual} mm",
        f(&c, "flatness_mm")
    );
    assert!(c["height_map"]["coefficients"].is_array(), "{c}");
    let svg = dir.join("shapes.svg");
    std::fs::write(
        &svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="90" height="90">
          <rect x="5" y="5" width="80" height="30" fill="none" stroke="black"/>
          <circle cx="45" cy="62" r="25" fill="none" stroke="black"/>
        </svg>"#,
    )
    .unwrap();
    let reference = default_board();
    let board = board_file.to_str().unwrap();
    for (name, source) in [
        ("text", vec!["text", "urdraw"]),
        ("svg", vec!["svg", svg.to_str().unwrap()]),
    ] {
        let out_dir = dir.join(name);
        let mut args = vec!["draw"];
        args.extend(&source);
        args.extend([
            "--method",
            "ik",
            "--quiet",
            "--surface",
            &spec,
            "--board",
            board,
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let out = urdraw(&args);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let m = check(
            &out_dir,
            "ik",
            &["--surface", &spec, "--reference-board", &reference],
        );
        assert!(f(&m, "max_force_error_n") < 1e-5, "{name}: {m}");
        assert!(f(&m, "coverage") >= 0.995, "{name}: {m}");
        let (lo, hi) = (
            f(&m, "min_force_after_contact_n"),
            f(&m, "max_force_after_contact_n"),
        );
        assert!(lo >= 0.2 && hi <= 5.0, "{name}: contact force {lo}–{hi} N");
        let run = &summary(&out_dir)["runs"][0];
        assert!(f(run, "ink_coverage") >= 0.995, "{name}: {run}");
        let limits = crate::motion_limits::check_limits(&out_dir, "ik");
        crate::motion_limits::assert_within_limits(&limits, name);
    }
}

#[test]
fn a_board_out_of_the_probes_reach_fails_naming_the_point() {
    let _machine = crate::shared();
    let out = urdraw(&["calibrate", "board", "--surface", "offset_mm=-15"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("probe point 1 (0.0, 0.0) mm: no contact within 20.0 mm")
            && stderr.contains("the pen is back above it"),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    let out = urdraw(&["calibrate", "board", "--points", "2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--points must be within 3–400, got 2"));
}
