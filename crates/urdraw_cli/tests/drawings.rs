use std::path::Path;

use serde_json::Value;

use urdraw_path::drawing::segment_distance;

use crate::support::urdraw;

pub fn polylines(svg: &str, class: &str) -> Vec<Vec<[f64; 2]>> {
    let tag = format!("class=\"{class}\"");
    svg.lines()
        .filter(|l| l.contains(&tag))
        .map(|l| {
            let pts = l
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            pts.split(' ')
                .map(|p| {
                    let mut it = p.split(',').map(|x| x.parse::<f64>().unwrap());
                    [it.next().unwrap(), it.next().unwrap()]
                })
                .collect()
        })
        .collect()
}

pub fn dist_to(p: &[f64; 2], lines: &[Vec<[f64; 2]>]) -> f64 {
    lines
        .iter()
        .flat_map(|l| {
            if l.len() == 1 {
                vec![segment_distance(p, &l[0], &l[0])]
            } else {
                l.windows(2)
                    .map(|w| segment_distance(p, &w[0], &w[1]))
                    .collect::<Vec<_>>()
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// The ink matches the planned strokes both ways, within `tol_mm`.
fn assert_ink_matches(out: &Path, method: &str, tol_mm: f64) {
    let svg = std::fs::read_to_string(out.join(method).join("drawing.svg")).unwrap();
    let planned = polylines(&svg, "planned");
    let ink = polylines(&svg, "ink");
    assert!(
        !planned.is_empty() && !ink.is_empty(),
        "{method}: nothing drawn"
    );
    for p in ink.iter().flatten() {
        let d = dist_to(p, &planned);
        assert!(
            d <= tol_mm,
            "{method}: ink at {p:?} is {d:.3} mm from every planned stroke"
        );
    }
    for p in planned.iter().flatten() {
        let d = dist_to(p, &ink);
        assert!(
            d <= tol_mm,
            "{method}: planned point {p:?} is {d:.3} mm from the ink"
        );
    }
}

fn summary(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = urdraw(args);
    assert!(
        o.status.success(),
        "urdraw {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn write_picture(path: &Path) {
    // A filled circle and a square: two closed outlines.
    let img = image::GrayImage::from_fn(200, 160, |x, y| {
        let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
        let circle = ((fx - 60.0).powi(2) + (fy - 80.0).powi(2)).sqrt() < 40.0;
        let square = (110.0..170.0).contains(&fx) && (50.0..110.0).contains(&fy);
        image::Luma([if circle || square { 30 } else { 230 }])
    });
    img.save(path).unwrap();
}

#[test]
fn a_picture_is_drawn_and_the_ink_matches_the_strokes() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("image");
    let png = d.join("shapes.png");
    write_picture(&png);
    let out = d.join("run");
    let text = ok(&[
        "draw",
        "image",
        png.to_str().unwrap(),
        "--method",
        "ik",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("IK"), "{text}");
    let s = summary(&out);
    assert_eq!(s["task"], "image");
    assert_eq!(s["drawing"]["strokes"], 2, "{}", s["drawing"]);
    let run = &s["runs"][0];
    assert_eq!(run["status"], "ok");
    assert!(run["max_stroke_deviation_m"].as_f64().unwrap() < 0.0005);
    assert!(
        run["waypoints"]
            .as_array()
            .unwrap()
            .iter()
            .all(|w| w["reached"] == true)
    );
    assert_ink_matches(&out, "ik", 0.5);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_picture_in_tone_is_drawn_as_hatching_and_as_taps_within_the_limits() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("tone");
    let png = d.join("shapes.png");
    write_picture(&png);
    let picture = png.to_str().unwrap();
    // Hatching: the ink is the planned lines and their joins.
    let out = d.join("hatch");
    ok(&[
        "draw",
        "image",
        picture,
        "--style",
        "hatch",
        "--pitch-mm",
        "2",
        "--size-mm",
        "40,40",
        "--method",
        "ik",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["runs"][0]["status"], "ok", "{}", s["runs"][0]);
    assert_ink_matches(&out, "ik", 0.5);
    // Stippling: every dot a tap — one ink mark each, where the dot is, that does not slide.
    let out = d.join("stipple");
    ok(&[
        "draw",
        "image",
        picture,
        "--style",
        "stipple",
        "--dots",
        "40",
        "--method",
        "ik",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["drawing"]["strokes"], 40, "{}", s["drawing"]);
    assert_eq!(s["drawing"]["points"], 40, "{}", s["drawing"]);
    assert_eq!(s["runs"][0]["ink_strokes"], 40, "{}", s["runs"][0]);
    let svg = std::fs::read_to_string(out.join("ik/drawing.svg")).unwrap();
    for mark in polylines(&svg, "ink") {
        let extent = mark
            .iter()
            .map(|p| (p[0] - mark[0][0]).hypot(p[1] - mark[0][1]))
            .fold(0.0, f64::max);
        assert!(extent <= 0.05, "an ink mark {extent:.3} mm long: {mark:?}");
    }
    assert_ink_matches(&out, "ik", 0.3);
    // The pen's limits hold in the air too: the hops are planned under them.
    let limits = crate::motion_limits::check_limits(&out, "ik");
    crate::motion_limits::assert_within_limits(&limits, "stipple");
    for (key, limit) in [
        ("max_pen_speed_m_per_s", 0.25),
        ("max_pen_accel_m_per_s2", 1.2),
    ] {
        let v = limits[key].as_f64().unwrap();
        assert!(v <= limit, "stipple: {key} = {v}, over {limit}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// An SVG of three stroke colours is three pens in the file's order; `--pen` draws one of
/// them where it is among the others, and its ink is that colour's paths (within 0.2 mm) and
/// nothing else; a pen the file does not have is refused naming its pens.
/// Three colours, two shapes each, the colours interleaved in the file.
pub const THREE_PENS_SVG: &str = r##"<svg xmlns="http://www.w3.org/2000/svg" width="120" height="80" viewBox="0 0 120 80">
  <rect x="5" y="5" width="30" height="30" fill="none" stroke="#1f77b4"/>
  <circle cx="60" cy="20" r="14" fill="none" stroke="#d62728"/>
  <path d="M 80 10 L 110 30" fill="none" stroke="#2ca02c"/>
  <rect x="5" y="45" width="30" height="30" fill="none" stroke="#1f77b4"/>
  <circle cx="60" cy="60" r="14" fill="none" stroke="#d62728"/>
  <path d="M 80 50 L 110 70" fill="none" stroke="#2ca02c"/>
</svg>"##;

/// [`THREE_PENS_SVG`] written into `dir`: its path, and `paths --json`'s strokes of each pen.
pub fn three_pens(dir: &Path) -> (String, Vec<Vec<Vec<[f64; 2]>>>) {
    let file = dir.join("pens.svg");
    std::fs::write(&file, THREE_PENS_SVG).unwrap();
    let svg = file.to_str().unwrap().to_string();
    let paths = crate::support::json_of(&["paths", "svg", &svg, "--json", "-"]);
    (svg, strokes_by_pen(&paths))
}

/// The ink of `colour` in a run's `METHOD/drawing.svg`, board mm.
pub fn ink_of(run: &Path, method: &str, colour: &str) -> Vec<Vec<[f64; 2]>> {
    std::fs::read_to_string(run.join(method).join("drawing.svg"))
        .unwrap()
        .lines()
        .filter(|l| l.contains(&format!("stroke=\"{colour}\"")))
        .flat_map(|l| polylines(l, "ink"))
        .collect()
}

/// `paths --json`'s strokes of each pen, board mm.
pub fn strokes_by_pen(paths: &Value) -> Vec<Vec<Vec<[f64; 2]>>> {
    let stroke_pens: Vec<usize> = paths["stroke_pens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_u64().unwrap() as usize)
        .collect();
    let mut by_pen = vec![Vec::new(); paths["pens"].as_array().unwrap().len()];
    for (s, &pen) in paths["strokes_m"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&stroke_pens)
    {
        by_pen[pen].push(
            s.as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap() * 1e3, p[1].as_f64().unwrap() * 1e3])
                .collect(),
        );
    }
    by_pen
}

/// Every point of `ink` within `mm` of `paths` and every point of `paths` within `mm` of
/// `ink`.
pub fn assert_same_lines(ink: &[Vec<[f64; 2]>], paths: &[Vec<[f64; 2]>], mm: f64, what: &str) {
    for p in ink.iter().flatten() {
        let d = dist_to(p, paths);
        assert!(d <= mm, "{what}: ink at {p:?} is {d:.3} mm from its paths");
    }
    for p in paths.iter().flatten() {
        let d = dist_to(p, ink);
        assert!(
            d <= mm,
            "{what}: the path's {p:?} is {d:.3} mm from the ink"
        );
    }
}

#[test]
fn three_colours_are_drawn_pen_by_pen_with_the_arm_held_at_each_pen_change() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("three-pens");
    let (svg, by_pen) = three_pens(&d);
    let svg = svg.as_str();
    let out = d.join("run");
    ok(&[
        "draw",
        "svg",
        svg,
        "--method",
        "ik",
        "--pen-change-wait-s",
        "0.5",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let log = std::fs::read_to_string(out.join("ik/run.jsonl")).unwrap();
    let events: Vec<Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Three pens in the file's order; the second and third each a change.
    let pens: Vec<(u64, &str, bool)> = events
        .iter()
        .filter(|e| e["event"] == "pen")
        .map(|e| {
            (
                e["pen"].as_u64().unwrap(),
                e["colour"].as_str().unwrap(),
                e["change"].as_bool().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        pens,
        [
            (0, "#1f77b4", false),
            (1, "#d62728", true),
            (2, "#2ca02c", true)
        ]
    );
    let changes: Vec<(f64, &str)> = events
        .iter()
        .filter(|e| {
            e["event"] == "message" && e["text"].as_str().unwrap().ends_with("change the pen")
        })
        .map(|e| (e["t"].as_f64().unwrap(), e["text"].as_str().unwrap()))
        .collect();
    let texts: Vec<&str> = changes.iter().map(|c| c.1).collect();
    assert_eq!(
        texts,
        [
            "pen 2 of 3 (#d62728): change the pen",
            "pen 3 of 3 (#2ca02c): change the pen"
        ]
    );
    // At each change the arm stands still for the 0.5 s asked, 100 mm above the board's
    // origin (the waypoint it holds at), then goes on.
    let states: Vec<(f64, Vec<f64>)> = events
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| (e["t"].as_f64().unwrap(), crate::support::floats(&e["q"])))
        .collect();
    for (t_change, text) in &changes {
        let held: Vec<&(f64, Vec<f64>)> = states
            .iter()
            .filter(|(t, _)| *t >= *t_change && *t <= t_change + 0.5)
            .collect();
        assert!(
            held.len() >= 240,
            "{text}: {} states in the hold",
            held.len()
        );
        let q0 = &held[0].1;
        for (t, q) in &held {
            let moved = q
                .iter()
                .zip(q0)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                moved < 1e-9,
                "{text}: the arm moved {moved:e} rad at t = {t}"
            );
        }
        let next_move = states
            .iter()
            .find(|(t, q)| *t > *t_change && q.iter().zip(q0).any(|(a, b)| (a - b).abs() > 1e-7))
            .map(|(t, _)| *t)
            .unwrap();
        assert!(
            next_move >= t_change + 0.5,
            "{text}: the arm moved again {:.3} s after the change began",
            next_move - t_change
        );
    }
    for name in ["pen 2 change", "pen 3 change"] {
        let w = events
            .iter()
            .find(|e| e["event"] == "waypoint" && e["name"] == name)
            .unwrap_or_else(|| panic!("{name} not reached"));
        assert!(w["d_r3_m"].as_f64().unwrap() < 1e-4, "{w}");
    }
    // Each pen's ink is its colour's paths, in its colour.
    for (pen, colour) in ["#1f77b4", "#d62728", "#2ca02c"].iter().enumerate() {
        let ink = ink_of(&out, "ik", colour);
        assert_eq!(ink.len(), 2, "{colour}: two shapes of ink");
        assert_same_lines(&ink, &by_pen[pen], 0.2, colour);
    }
    // The report's drawing too, from the record alone.
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    for colour in ["#1f77b4", "#d62728", "#2ca02c"] {
        let coloured = report
            .split("<polyline class=\"ink\"")
            .skip(1)
            .filter(|l| {
                l.split("/>")
                    .next()
                    .is_some_and(|own| own.contains(&format!("stroke=\"{colour}\"")))
            })
            .count();
        assert_eq!(coloured, 2, "{colour}: the report's ink");
    }
    let s = summary(&out);
    let strokes: Vec<u64> = s["pens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["strokes"].as_u64().unwrap())
        .collect();
    assert_eq!(strokes, [2, 2, 2]);
    // Every motion limit holds through the stops and holds.
    let limits = crate::motion_limits::check_limits(&out, "ik");
    crate::motion_limits::assert_within_limits(&limits, "three pens");
    // A controller's change waits for Enter: without a terminal, and without a set wait,
    // nothing is sent (the check comes before any connection).
    crate::support::assert_fails(
        &[
            "draw",
            "svg",
            svg,
            "--robot",
            "ur://127.0.0.1",
            "--method",
            "ik",
        ],
        "a drawing of 3 pens stops for each pen change on ur://127.0.0.1, and standard input is not a terminal this process can read (not one, or a background job's): pass --pen-change-wait-s S (nothing sent)",
    );
    // Each method would start with the last pen in the holder.
    crate::support::assert_fails(
        &[
            "draw",
            "svg",
            svg,
            "--robot",
            "ur://127.0.0.1",
            "--pen-change-wait-s",
            "1",
        ],
        "a drawing of 3 pens is drawn by one method at a time on ur://127.0.0.1",
    );
    crate::support::assert_fails(
        &["draw", "svg", svg, "--pen-change-wait-s", "-1"],
        "--pen-change-wait-s",
    );
    // A pen change on the board: refused, naming the joints and the height.
    crate::support::assert_fails(
        &[
            "draw",
            "svg",
            svg,
            "--pen-change-joints",
            "2.7498,-1.0955,1.6680,0.9983,1.5708,-1.9626",
        ],
        "--pen-change-joints 2.7498,-1.0955,1.6680,0.9983,1.5708,-1.9626: the pen there is 0.0 mm above the board",
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_svgs_colours_are_pens_and_pen_draws_one_where_it_is() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("pens");
    let file = d.join("pens.svg");
    std::fs::write(&file, THREE_PENS_SVG).unwrap();
    let svg = file.to_str().unwrap();
    let all = crate::support::json_of(&["paths", "svg", svg, "--json", "-"]);
    let pens: Vec<(&str, u64)> = all["pens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["colour"].as_str().unwrap(),
                p["strokes"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(pens, [("#1f77b4", 2), ("#d62728", 2), ("#2ca02c", 2)]);
    // The strokes come pen by pen, in the pens' order.
    let stroke_pens: Vec<u64> = all["stroke_pens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_u64().unwrap())
        .collect();
    assert_eq!(stroke_pens, [0, 0, 1, 1, 2, 2]);
    let red: Vec<Vec<[f64; 2]>> = all["strokes_m"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&stroke_pens)
        .filter(|(_, p)| **p == 1)
        .map(|(s, _)| {
            s.as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap() * 1e3, p[1].as_f64().unwrap() * 1e3])
                .collect()
        })
        .collect();
    let out = d.join("red");
    ok(&[
        "draw",
        "svg",
        svg,
        "--pen",
        "#d62728",
        "--method",
        "ik",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["pens"][1]["strokes"], 2, "{}", s["pens"]);
    assert_eq!(s["pens"][0]["strokes"], 0, "{}", s["pens"]);
    let drawn = std::fs::read_to_string(out.join("ik/drawing.svg")).unwrap();
    let ink = polylines(&drawn, "ink");
    assert_eq!(ink.len(), 2, "two red circles");
    for p in ink.iter().flatten() {
        let d = dist_to(p, &red);
        assert!(d <= 0.2, "ink at {p:?} is {d:.3} mm from the red paths");
    }
    for p in red.iter().flatten() {
        let d = dist_to(p, &ink);
        assert!(d <= 0.2, "the red path's {p:?} is {d:.3} mm from the ink");
    }
    // The estimates per pen, in `paths` and `--dry-run` alike.
    let paths = ok(&["paths", "svg", svg]);
    let dry = ok(&["draw", "svg", svg, "--dry-run"]);
    for text in [&paths, &dry] {
        assert!(
            text.contains("pen 2 of 3 #d62728: 2 strokes, 0.1506 m down"),
            "{text}"
        );
    }
    let o = urdraw(&["paths", "svg", svg, "--pen", "#00ff00"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--pen `#00ff00`") && err.contains("its pens: #1f77b4, #d62728, #2ca02c"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn svg_and_text_are_drawn_by_rr() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("svg");
    let file = d.join("shapes.svg");
    std::fs::write(
        &file,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="60">
          <rect x="5" y="5" width="40" height="30" fill="none" stroke="black"/>
          <circle cx="75" cy="30" r="20" fill="none" stroke="black"/>
          <path d="M5,50 C20,40 40,60 95,50" fill="none" stroke="black" transform="translate(0,2)"/>
        </svg>"#,
    )
    .unwrap();
    let out = d.join("svg-run");
    ok(&[
        "draw",
        "svg",
        file.to_str().unwrap(),
        "--method",
        "rr",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(summary(&out)["drawing"]["strokes"], 3);
    assert_ink_matches(&out, "rr", 0.5);
    let out = d.join("text-run");
    ok(&[
        "draw",
        "text",
        "HI",
        "--method",
        "ik",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["drawing"]["strokes"], 4, "H has three strokes, I one");
    assert_eq!(s["runs"][0]["ink_strokes"], 4);
    assert_ink_matches(&out, "ik", 0.5);
    // A tilted board from three taught points (about 37° about the board's x axis): the pen
    // follows the board's normal and the ink lands on the tilted plane.
    let out = d.join("tilted-run");
    ok(&[
        "draw",
        "text",
        "HI",
        "--board",
        "0.44,-0.11,0.05;0.45,-0.01,0.05;0.40,-0.10,0.08",
        "--method",
        "ik",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["runs"][0]["status"], "ok");
    assert_eq!(s["runs"][0]["ink_strokes"], 4);
    assert_ink_matches(&out, "ik", 0.5);
    // The board's +y points toward the taught Y point...
    let rows = s["setup"]["base_from_board"].as_array().unwrap();
    let y_axis: Vec<f64> = (0..3).map(|i| rows[i][1].as_f64().unwrap()).collect();
    let toward_y = [-0.04, 0.01, 0.03];
    assert!(
        (0..3).map(|i| y_axis[i] * toward_y[i]).sum::<f64>() > 0.0,
        "board y {y_axis:?}"
    );
    // ...and a Y point on the right of the X direction (seen from above) would turn the
    // board face down: refused, not silently turned over.
    crate::support::assert_fails(
        &[
            "paths",
            "text",
            "HI",
            "--board",
            "0.44,-0.11,0.05;0.45,-0.01,0.05;0.48,-0.12,0.08",
        ],
        "would face down",
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn splines_through_taught_points() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("spline");
    let pts = d.join("points.csv");
    std::fs::write(&pts, "# x,y,z in base (m)\n0.44,-0.11,0.05\n0.46,-0.08,0.05\n0.43,-0.05,0.05\n0.45,-0.02,0.05\n0.47,0.0,0.05\n").unwrap();
    let out = d.join("run");
    ok(&[
        "draw",
        "spline",
        "--points",
        pts.to_str().unwrap(),
        "--through",
        "--method",
        "jt",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out);
    assert_eq!(s["task"], "spline");
    let samples = s["spline"]["samples_m"].as_array().unwrap();
    assert_eq!(samples.len(), 100);
    // The interpolating spline's samples start and end at the first and last control points.
    let first: Vec<f64> = samples[0]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((first[0] - 0.44).abs() < 1e-9 && (first[1] + 0.11).abs() < 1e-9);
    let run = &s["runs"][0];
    assert_eq!(run["status"], "ok");
    let waypoints = run["waypoints"].as_array().unwrap();
    assert_eq!(waypoints.len(), 103, "start, above, 100 samples, end above");
    // The samples are corners of one tracked stroke, blended within 0.1 mm; pen-up corners
    // within 1 mm (each measured at the tick after the blend's middle).
    for (w, planned) in waypoints.iter().zip(s["plan"].as_array().unwrap()) {
        let bound = if planned["on_board"] == true {
            1.001e-4
        } else {
            1.001e-3
        };
        let d = w["d_r3_m"].as_f64().unwrap();
        assert!(d <= bound, "{}: {d}", w["name"]);
    }
    assert_ink_matches(&out, "jt", 0.5);
    // Joints as taught points, with sample spacing instead of a count.
    let joints = d.join("joints.csv");
    std::fs::write(&joints, "2.7498,-1.0955,1.6680,0.9983,1.5708,-1.9626\n2.80,-1.09,1.66,1.00,1.5708,-1.91\n2.86,-1.08,1.65,1.005,1.5708,-1.85\n2.92,-1.075,1.64,1.01,1.5708,-1.79\n2.9779,-1.0733,1.6324,1.0117,1.5708,-1.7345\n").unwrap();
    let text = ok(&[
        "paths",
        "spline",
        "--joints",
        joints.to_str().unwrap(),
        "--spacing",
        "5",
    ]);
    assert!(
        text.contains("points:") && text.contains("est. drawing time"),
        "{text}"
    );
    // Too few points: a clear error.
    std::fs::write(&pts, "0.44,-0.11,0.05\n0.46,-0.08,0.05\n").unwrap();
    let o = urdraw(&["draw", "spline", "--points", pts.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 4 control points"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn paths_writes_strokes_and_statistics() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("paths");
    let png = d.join("shapes.png");
    write_picture(&png);
    let (svg, json) = (d.join("plan.svg"), d.join("plan.json"));
    let text = ok(&[
        "paths",
        "image",
        png.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    for key in [
        "strokes:",
        "points:",
        "pen-down length:",
        "pen-up length:",
        "est. drawing time:",
    ] {
        assert!(text.contains(key), "{text}");
    }
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "strokes",
        "points",
        "pen_down_length_m",
        "pen_up_length_m",
        "estimated_duration_s",
    ] {
        assert!(
            v["stats"][key].is_number(),
            "stats lack {key}: {}",
            v["stats"]
        );
    }
    assert_eq!(v["strokes_m"].as_array().unwrap().len(), 2);
    let doc = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(polylines(&doc, "planned").len(), 2);
    assert_eq!(
        polylines(&doc, "travel").len(),
        1,
        "one pen-up move between two strokes"
    );
    assert!(doc.contains("stroke-dasharray"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn preflight_rejects_a_drawing_partly_outside_the_box() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("preflight");
    let out = d.join("run");
    // A board near the box's x_min face (table x = −0.6 m): along 200 mm of "HI" the wrist
    // swings out of the box on the fourth stroke. The first three strokes are fine; the error
    // names the fourth.
    let o = urdraw(&[
        "draw",
        "text",
        "HI",
        "--board",
        "0.42,0.1,0.05;0.52,0.15,0.05",
        "--size-mm",
        "200,60",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("preflight: waypoint stroke 4 point 2: unsafe path: joint 4 frame"),
        "{stderr}"
    );
    assert!(stderr.contains("safety box through face x_min"), "{stderr}");
    for method in ["ik", "rr", "jt"] {
        let log = std::fs::read_to_string(out.join(method).join("run.jsonl")).unwrap();
        assert!(!log.contains("\"command\""), "{method}: a command was sent");
        assert!(log.contains("\"error\""));
    }
    assert_eq!(summary(&out)["preflight"]["ok"], false);
    // 60 cm of text from the default board toward and past the base: the stroke on which
    // the arm, followed continuously, would leave the box is named (the only safe IK
    // solutions there are on another branch, which the pen cannot reach while down).
    let o = urdraw(&[
        "draw",
        "text",
        "HELLO WORLD",
        "--size-mm",
        "600,60",
        "--dry-run",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr.contains("waypoint stroke 9 point 2: unsafe path")
            && stderr.contains("leaves the safety box"),
        "{stderr}"
    );
    // --dry-run: the preflight alone; a good drawing passes and nothing runs.
    let out = d.join("dry");
    let text = ok(&[
        "draw",
        "text",
        "HI",
        "--dry-run",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(text.contains("preflight ok"), "{text}");
    assert!(!out.join("ik").exists());
    assert_eq!(summary(&out)["preflight"]["ok"], true);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_reader_that_goes_away_ends_urdraw_quietly() {
    let _machine = crate::shared();
    // `urdraw draw text … --json | head -c 10`: 100 kB of JSON into a pipe closed after 10
    // bytes ends with the status of a cut-off pipe writer, not a panic.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["draw", "text", "HELLO WORLD", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 10];
    std::io::Read::read_exact(child.stdout.as_mut().unwrap(), &mut first).unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}

#[test]
fn text_height_sets_the_capital_height_and_is_refused_when_it_does_not_fit() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("text-height");
    let json = d.join("hi.json");
    ok(&[
        "paths",
        "text",
        "HI",
        "--height-mm",
        "10",
        "--json",
        json.to_str().unwrap(),
    ]);
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ys: Vec<f64> = v["strokes_m"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s.as_array().unwrap().iter())
        .map(|p| p[1].as_f64().unwrap())
        .collect();
    let height = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - ys.iter().copied().fold(f64::INFINITY, f64::min);
    assert!((height - 0.010).abs() < 1e-9, "H and I are {height} m tall");
    crate::support::assert_fails(
        &["paths", "text", "HELLO WORLD", "--height-mm", "30"],
        "--height-mm 30: the text is",
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_dash_as_a_file_name_is_standard_output_or_input() {
    let _machine = crate::shared();
    let d = crate::support::out_dir("dash");
    // `--json -` and `--svg -` write to standard output, and no file named `-` appears.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["paths", "text", "HI", "--json", "-"])
        .current_dir(&*d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json_at = stdout.find("{\n").expect("the JSON document on stdout");
    let doc: serde_json::Value = serde_json::from_str(&stdout[json_at..]).unwrap();
    assert!(!doc["strokes_m"].as_array().unwrap().is_empty());
    assert!(!d.join("-").exists(), "a file named - was written");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(["paths", "text", "HI", "--svg", "-"])
        .current_dir(&*d)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("<svg"));
    assert!(!d.join("-").exists());
    // An SVG, a spline's points and a picture read from standard input.
    let from_stdin = |args: &[&str], input: &[u8]| {
        use std::io::Write as _;
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_urdraw"))
            .args(args)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(input).unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        let at = stdout.find("{\n").expect("JSON on stdout");
        serde_json::from_str::<serde_json::Value>(&stdout[at..]).unwrap()
    };
    let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"><path d="M10 10 L90 10 L90 90" stroke="black" fill="none"/></svg>"#;
    let doc = from_stdin(&["paths", "svg", "-", "--json", "-"], svg);
    assert_eq!(doc["strokes_m"].as_array().unwrap().len(), 1);
    let points = b"0.40,-0.12,0.05\n0.42,-0.10,0.05\n0.44,-0.12,0.05\n0.46,-0.10,0.05\n";
    let doc = from_stdin(&["paths", "spline", "--points", "-", "--json", "-"], points);
    assert_eq!(doc["strokes_m"].as_array().unwrap().len(), 1);
    let mut png = Vec::new();
    image::GrayImage::from_fn(64, 64, |x, y| {
        image::Luma([if (16..48).contains(&x) && (16..48).contains(&y) {
            0
        } else {
            255
        }])
    })
    .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
    .unwrap();
    let doc = from_stdin(&["paths", "image", "-", "--json", "-"], &png);
    assert!(!doc["strokes_m"].as_array().unwrap().is_empty());
}
