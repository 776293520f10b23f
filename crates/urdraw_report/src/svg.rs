//! Plain SVG writing for drawings (board millimetres, y up), deterministic: fixed float
//! formatting, layers in a fixed order.

/// Polylines, board millimetres.
pub type Lines = Vec<Vec<[f64; 2]>>;

/// One group of polylines with one style.
pub struct Layer<'a> {
    class: &'static str,
    style: std::borrow::Cow<'static, str>,
    lines: &'a [Vec<[f64; 2]>],
}

/// The ink's colour when the pen has none of its own.
pub const INK_COLOUR: &str = "#123";

/// `colour` if it is a colour these files may carry (`#rrggbb`), else `None`: a colour read
/// from a record is written into SVG and HTML only in this form.
pub fn pen_colour(colour: &str) -> Option<&str> {
    let hex = colour.strip_prefix('#')?;
    (hex.len() == 6 && hex.bytes().all(|b| b.is_ascii_hexdigit())).then_some(colour)
}

impl<'a> Layer<'a> {
    /// Planned pen-down strokes.
    pub fn planned(lines: &'a [Vec<[f64; 2]>]) -> Self {
        Self {
            class: "planned",
            style: "stroke=\"#9ab\" stroke-width=\"1.2\"".into(),
            lines,
        }
    }
    /// Pen-up travel, dashed.
    pub fn travel(lines: &'a [Vec<[f64; 2]>]) -> Self {
        Self {
            class: "travel",
            style: "stroke=\"#bbb\" stroke-width=\"0.4\" stroke-dasharray=\"2 2\"".into(),
            lines,
        }
    }
    /// Where the pen was down by the plan but pressed under the ink force (red).
    pub fn missing(lines: &'a [Vec<[f64; 2]>]) -> Self {
        Self {
            class: "missing",
            style: "stroke=\"#d62728\" stroke-width=\"0.9\"".into(),
            lines,
        }
    }
    /// Ink the simulator left.
    pub fn ink(lines: &'a [Vec<[f64; 2]>]) -> Self {
        Self::ink_of(lines, INK_COLOUR)
    }
    /// Ink of the pen of `colour` (`#rrggbb`; another form is drawn as [`INK_COLOUR`]).
    pub fn ink_of(lines: &'a [Vec<[f64; 2]>], colour: &str) -> Self {
        let colour = pen_colour(colour).unwrap_or(INK_COLOUR);
        Self {
            class: "ink",
            style: format!("stroke=\"{colour}\" stroke-width=\"0.5\"").into(),
            lines,
        }
    }
}

/// Ink lines grouped by pen (`line_pens`: each line's pen; a line without one is pen 0), in
/// the pens' order, each group with its colour (`colour_of`, `#rrggbb`, or the ink colour).
pub fn ink_by_pen(
    ink: &[Vec<[f64; 2]>],
    line_pens: &[usize],
    colour_of: impl Fn(usize) -> Option<String>,
) -> Vec<(String, Lines)> {
    let mut groups: Vec<(usize, String, Lines)> = Vec::new();
    for (k, line) in ink.iter().enumerate() {
        let pen = line_pens.get(k).copied().unwrap_or(0);
        match groups.iter_mut().find(|g| g.0 == pen) {
            Some(g) => g.2.push(line.clone()),
            None => groups.push((
                pen,
                colour_of(pen).unwrap_or_else(|| INK_COLOUR.to_string()),
                vec![line.clone()],
            )),
        }
    }
    groups.sort_by_key(|g| g.0);
    groups.into_iter().map(|(_, c, l)| (c, l)).collect()
}

/// The planned legs between consecutive waypoints given as board points (mm) with their
/// on-board flag: a leg between two on-board points is a stroke (consecutive strokes are
/// joined into one polyline), an on-board point alone between two others is a tap (a stroke
/// of no length: a dot), any other leg with some horizontal extent is travel.
pub fn planned_layers(points: &[([f64; 2], bool)]) -> (Lines, Lines) {
    let mut strokes: Lines = Vec::new();
    let mut travel: Lines = Vec::new();
    let mut in_stroke = false;
    for (i, w) in points.windows(2).enumerate() {
        let ((a, a_on), (b, b_on)) = (w[0], w[1]);
        let after_b = points.get(i + 2).is_some_and(|(_, on)| *on);
        if b_on && !a_on && !after_b {
            strokes.push(vec![b, b]);
        }
        if a_on && b_on {
            match strokes.last_mut() {
                Some(s) if in_stroke => s.push(b),
                _ => strokes.push(vec![a, b]),
            }
            in_stroke = true;
        } else {
            in_stroke = false;
            if (a[0] - b[0]).abs() + (a[1] - b[1]).abs() > 1e-9 {
                travel.push(vec![a, b]);
            }
        }
    }
    (strokes, travel)
}

/// An SVG document of the layers, its view box the layers' bounds plus 10 mm.
pub fn document(title: &str, layers: &[Layer<'_>]) -> String {
    document_with(title, layers, "")
}

/// [`document`] with extra attributes on the `<svg>` element (an id, a class).
pub fn document_with(title: &str, layers: &[Layer<'_>], attributes: &str) -> String {
    let points = || layers.iter().flat_map(|l| l.lines.iter().flatten());
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in points() {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    if !x0.is_finite() {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let margin = 10.0;
    let (x0, y0, x1, y1) = (x0 - margin, y0 - margin, x1 + margin, y1 + margin);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{:.3} {:.3} {:.3} {:.3}\" width=\"{:.0}mm\" height=\"{:.0}mm\"{attributes}>\n",
        x0,
        -y1,
        x1 - x0,
        y1 - y0,
        x1 - x0,
        y1 - y0
    );
    svg.push_str(&format!("<title>{title}</title>\n"));
    svg.push_str("<g fill=\"none\" stroke-linecap=\"round\" stroke-linejoin=\"round\" transform=\"scale(1,-1)\">\n");
    for layer in layers {
        for line in layer.lines {
            // A single point twice: a line of no length, drawn as a dot by its round cap.
            let twice;
            let line = if let [p] = line.as_slice() {
                twice = [*p, *p];
                &twice[..]
            } else {
                line.as_slice()
            };
            let pts: Vec<String> = line
                .iter()
                .map(|p| format!("{:.3},{:.3}", p[0], p[1]))
                .collect();
            svg.push_str(&format!(
                "<polyline class=\"{}\" points=\"{}\" {}/>\n",
                layer.class,
                pts.join(" "),
                layer.style
            ));
        }
    }
    svg.push_str("</g>\n</svg>\n");
    svg
}
