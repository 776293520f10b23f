use urdraw_path::drawing::{Drawing, polyline_length};
use urdraw_path::svg;
use urdraw_path::text::Font;

fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
    (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol
}

#[test]
fn svg_rect_circle_and_transformed_curves() {
    let doc = r#"<svg xmlns="http://www.w3.org/2000/svg" width="300" height="200">
      <rect x="10" y="10" width="80" height="40" fill="none" stroke="black"/>
      <circle cx="50" cy="120" r="30" fill="none" stroke="black"/>
      <g transform="translate(100,0) scale(2)">
        <path d="M0,0 C10,0 10,10 20,10 Q30,10 30,20" fill="none" stroke="black"/>
      </g>
    </svg>"#;
    let tol = 0.05;
    let strokes = svg::parse(doc, tol).unwrap();
    assert_eq!(strokes.len(), 3, "{strokes:?}");
    // The rectangle: a closed outline through its four corners, 240 units long.
    let rect = &strokes[0];
    for corner in [[10.0, 10.0], [90.0, 10.0], [90.0, 50.0], [10.0, 50.0]] {
        assert!(
            rect.iter().any(|p| close(*p, corner, 1e-4)),
            "corner {corner:?} missing"
        );
    }
    assert!((polyline_length(rect) - 240.0).abs() < 1e-3);
    // The circle: every point on it, the length within 1% of 2πr.
    let circle = &strokes[1];
    for p in circle {
        let r = ((p[0] - 50.0).powi(2) + (p[1] - 120.0).powi(2)).sqrt();
        assert!((r - 30.0).abs() <= tol + 1e-3, "circle point at r = {r}");
    }
    let c = polyline_length(circle);
    assert!(
        (c / (std::f64::consts::TAU * 30.0) - 1.0).abs() < 0.01,
        "circumference {c}"
    );
    // The curves, through the group's transform: x' = 100 + 2x, y' = 2y.
    let curve = &strokes[2];
    assert!(close(curve[0], [100.0, 0.0], 1e-4));
    assert!(close(*curve.last().unwrap(), [160.0, 40.0], 1e-4));
    let cubic = |t: f64| -> [f64; 2] {
        let (p0, p1, p2, p3) = ([0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [20.0, 10.0]);
        let u = 1.0 - t;
        let f = |i: usize| {
            u * u * u * p0[i]
                + 3.0 * u * u * t * p1[i]
                + 3.0 * u * t * t * p2[i]
                + t * t * t * p3[i]
        };
        [100.0 + 2.0 * f(0), 2.0 * f(1)]
    };
    for k in 0..=20 {
        let q = cubic(k as f64 / 20.0);
        let nearest = curve
            .windows(2)
            .map(|w| urdraw_path::drawing::segment_distance(&q, &w[0], &w[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= tol + 1e-3,
            "curve point {q:?} is {nearest} from the flattening"
        );
    }
    assert!(svg::parse("<svg", 0.1).is_err());
}

/// An SVG's pens: its stroke colours in the order they first appear (a `rgb()` colour the
/// same pen as its hex; a filled shape with no stroke its fill's), or, when it has Inkscape
/// layers, its layers (labelled, coloured by their first stroke).
#[test]
fn an_svgs_pens_are_its_colours_or_its_layers() {
    let dir = std::env::temp_dir().join(format!("urdraw-pens-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pipeline = urdraw_path::drawing::Pipeline::default();
    let limits = svg::SvgLimits::default();
    let colours = dir.join("colours.svg");
    std::fs::write(
        &colours,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="60" viewBox="0 0 100 60">
  <rect x="5" y="5" width="20" height="20" fill="none" stroke="#1f77b4"/>
  <circle cx="50" cy="15" r="10" fill="none" stroke="#D62728"/>
  <rect x="5" y="35" width="20" height="20" fill="#2ca02c"/>
  <circle cx="50" cy="45" r="10" fill="none" stroke="rgb(214,39,40)"/>
  <path d="M 70 10 L 95 50" fill="none" stroke="#1f77b4"/>
</svg>"##,
    )
    .unwrap();
    let got = svg::load_fitted_pens(&colours, &pipeline, 1e-4, &limits).unwrap();
    let names: Vec<String> = got.pens.iter().map(ToString::to_string).collect();
    assert_eq!(names, ["#1f77b4", "#d62728", "#2ca02c"]);
    assert_eq!(got.pen_of, [0, 1, 2, 1, 0]);
    assert!(got.pens[1].is("#d62728") && got.pens[1].is("D62728") && !got.pens[1].is("#d62729"));
    let layers = dir.join("layers.svg");
    std::fs::write(
        &layers,
        r##"<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="100" height="60" viewBox="0 0 100 60">
  <path d="M 1 1 L 9 9" stroke="#777777" fill="none"/>
  <g inkscape:groupmode="layer" id="layer1" inkscape:label="Outline">
    <rect x="5" y="5" width="20" height="20" fill="none" stroke="#000000"/>
    <g><circle cx="50" cy="15" r="10" fill="none" stroke="#ff0000"/></g>
  </g>
  <g inkscape:groupmode="layer" id="layer2" inkscape:label="Shading">
    <path d="M 70 10 L 95 50" fill="none" stroke="#0000ff"/>
  </g>
</svg>"##,
    )
    .unwrap();
    let got = svg::load_fitted_pens(&layers, &pipeline, 1e-4, &limits).unwrap();
    let names: Vec<String> = got.pens.iter().map(ToString::to_string).collect();
    assert_eq!(
        names,
        [
            "#777777 (layer (no layer))",
            "#000000 (layer Outline)",
            "#0000ff (layer Shading)"
        ]
    );
    assert_eq!(got.pen_of, [0, 1, 1, 2]);
    assert!(got.pens[2].is("Shading"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn text_hi_has_the_strokes_of_h_and_i() {
    let font = Font::builtin();
    // ASCII 32 to 127, every one.
    assert_eq!(font.len(), 96);
    // The file it was built from reads the same.
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fonts/futural.jhf");
    assert_eq!(Font::load(&file).unwrap(), font);
    let strokes = font.layout("HI").unwrap();
    // H: two uprights and a bar; I: one upright.
    assert_eq!(strokes.len(), 4, "{strokes:?}");
    let d = Drawing::new(strokes.clone());
    let (lo, hi) = d.bounds().unwrap();
    assert!(hi[1] - lo[1] > 15.0, "cap height {}", hi[1] - lo[1]);
    let uprights = strokes
        .iter()
        .filter(|s| s.len() == 2 && s[0][0] == s[1][0] && (s[0][1] - s[1][1]).abs() > 15.0)
        .count();
    assert_eq!(uprights, 3);
    let bars = strokes
        .iter()
        .filter(|s| s.len() == 2 && s[0][1] == s[1][1])
        .count();
    assert_eq!(bars, 1);
    // The I is to the right of the H.
    let x_of = |s: &Vec<[f64; 2]>| s[0][0];
    assert!(x_of(&strokes[3]) > x_of(&strokes[0]).max(x_of(&strokes[1])));
    assert!(matches!(
        font.layout("é"),
        Err(urdraw_path::text::TextError::NoGlyph { .. })
    ));
    assert!(Font::parse("12345 10", "x").is_err());
}
