//! SVG files to strokes: parsed with usvg (shapes, paths, `<use>`, CSS, units and transforms
//! resolved), every visible path's segments flattened within a tolerance, in SVG user units
//! (y down). Fills are ignored: a plotter draws outlines. `<text>` is not drawn (usvg is
//! built without fonts); use `urdraw draw text` for lettering.

use usvg::tiny_skia_path::{PathSegment, Point};
use usvg::{Group, Node, Options, Tree};

use crate::drawing::Point2;

/// Why an SVG cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SvgError {
    /// The file could not be read.
    #[error("cannot read SVG {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// It holds more than its limits allow.
    #[error("SVG {path}: {message}")]
    TooLarge {
        /// The file.
        path: String,
        /// What is over which limit.
        message: String,
    },
    /// usvg rejected it.
    #[error("cannot parse SVG {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// usvg's message.
        message: String,
    },
}

/// The most path segments an SVG may have by default.
pub const MAX_SEGMENTS: usize = 200_000;

/// How much an SVG may hold: checked before and while it is flattened, so that no file makes
/// urdraw allocate without bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SvgLimits {
    /// The largest file, bytes (read before parsing).
    pub max_bytes: u64,
    /// The most path segments (lines, curves, closes), counted after parsing.
    pub max_segments: usize,
    /// The most points the flattened strokes may have.
    pub max_points: usize,
}

impl Default for SvgLimits {
    /// 100 MB, 200,000 segments, 1,000,000 points.
    fn default() -> Self {
        Self {
            max_bytes: 100_000_000,
            max_segments: MAX_SEGMENTS,
            max_points: 1_000_000,
        }
    }
}

/// Reads an SVG file into strokes; `tolerance` is the largest distance (user units) between
/// a curve and its flattened polyline.
pub fn load(path: &std::path::Path, tolerance: f64) -> Result<Vec<Vec<Point2>>, SvgError> {
    let (tree, _) = read_tree(path, &SvgLimits::default())?;
    Ok(
        flatten(&tree, &Layers::new(), tolerance, &SvgLimits::default())
            .map_err(|e| e.at(path))?
            .0,
    )
}

/// Parses SVG text into strokes (see [`load`]).
pub fn parse(text: &str, tolerance: f64) -> Result<Vec<Vec<Point2>>, String> {
    let tree = Tree::from_str(text, &Options::default()).map_err(|e| e.to_string())?;
    let limits = SvgLimits::default();
    count_segments(&tree, &limits).map_err(|e| e.to_string())?;
    Ok(flatten(&tree, &Layers::new(), tolerance, &limits)
        .map_err(|e| e.to_string())?
        .0)
}

/// Reads and parses `path` within `limits` (its size, then its segments), with its Inkscape
/// layers.
fn read_tree(path: &std::path::Path, limits: &SvgLimits) -> Result<(Tree, Layers), SvgError> {
    let io = |source| SvgError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = if crate::input::is_stdin(path) {
        // `-`: standard input, held to the same size.
        let bytes = crate::input::read_stdin(limits.max_bytes).map_err(io)?;
        String::from_utf8(bytes).map_err(|e| io(std::io::Error::other(e)))?
    } else {
        read_file(path, limits)?
    };
    parse_tree(path, &text, limits)
}

/// The SVG file's text, refused when it is larger than `limits` allow.
fn read_file(path: &std::path::Path, limits: &SvgLimits) -> Result<String, SvgError> {
    let io = |source| SvgError::Io {
        path: path.display().to_string(),
        source,
    };
    let bytes = std::fs::metadata(path).map_err(io)?.len();
    if bytes > limits.max_bytes {
        return Err(Budget {
            what: "bytes",
            count: bytes as usize,
            limit: limits.max_bytes as usize,
            flag: "a larger SVG file is refused",
        }
        .at(path));
    }
    std::fs::read_to_string(path).map_err(io)
}

/// Parses the SVG `text` read from `path` within `limits` (its segments), with its Inkscape
/// layers.
fn parse_tree(
    path: &std::path::Path,
    text: &str,
    limits: &SvgLimits,
) -> Result<(Tree, Layers), SvgError> {
    let parse = |message: String| SvgError::Parse {
        path: path.display().to_string(),
        message,
    };
    let xml = usvg::roxmltree::Document::parse_with_options(
        text,
        usvg::roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .map_err(|e| parse(e.to_string()))?;
    // usvg copies every `<use>`'s target (and every marker at every vertex): a small file
    // can expand a thousandfold per level. Estimated on the XML first, as usvg would expand it.
    let estimate = expanded_segments(&xml);
    if estimate > limits.max_segments as f64 {
        return Err(Budget {
            what: "path segments (with every <use> and marker expanded)",
            count: estimate.min(usize::MAX as f64) as usize,
            limit: limits.max_segments,
            flag: "raise it with --max-segments",
        }
        .at(path));
    }
    let tree = Tree::from_xmltree(&xml, &Options::default()).map_err(|e| parse(e.to_string()))?;
    count_segments(&tree, limits).map_err(|e| e.at(path))?;
    Ok((tree, layers_of(&xml)))
}

/// Inkscape's layers: the id of every `<g inkscape:groupmode="layer">` (usvg keeps every
/// group's id) and its label (`inkscape:label`, else the id).
type Layers = std::collections::HashMap<String, String>;

const INKSCAPE: &str = "http://www.inkscape.org/namespaces/inkscape";

fn layers_of(doc: &usvg::roxmltree::Document<'_>) -> Layers {
    doc.descendants()
        .filter(|n| {
            n.tag_name().name() == "g" && n.attribute((INKSCAPE, "groupmode")) == Some("layer")
        })
        .filter_map(|n| {
            let id = n.attribute("id")?;
            let label = n.attribute((INKSCAPE, "label")).unwrap_or(id);
            Some((id.to_string(), label.to_string()))
        })
        .collect()
}

/// A pen of a drawing: an Inkscape layer, or (in a file without layers) a stroke colour.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pen {
    /// `#rrggbb`: the layer's first stroke colour, or the pen's colour.
    pub colour: String,
    /// The layer's label, when the pens are layers.
    pub layer: Option<String>,
}

impl Pen {
    /// The pen as an operator is told of it: its colour, and its layer's label when the
    /// pens are layers (`#d62728, layer Outline`).
    pub fn label(&self) -> String {
        match &self.layer {
            Some(layer) => format!("{}, layer {layer}", self.colour),
            None => self.colour.clone(),
        }
    }

    /// Whether `name` names this pen: its layer's label, or its colour (`#rrggbb` or `rrggbb`,
    /// any case).
    pub fn is(&self, name: &str) -> bool {
        let hex = name.trim_start_matches('#');
        self.layer.as_deref() == Some(name)
            || self
                .colour
                .trim_start_matches('#')
                .eq_ignore_ascii_case(hex)
    }
}

impl std::fmt::Display for Pen {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.layer {
            Some(layer) => write!(f, "{} (layer {layer})", self.colour),
            None => f.write_str(&self.colour),
        }
    }
}

/// Where a flattened stroke came from: its layer and its path's colour.
#[derive(Clone, Debug, PartialEq)]
struct Origin {
    layer: Option<String>,
    colour: [u8; 3],
}

/// A path's colour: its stroke's, else its fill's (a plotter outlines it), else black.
fn colour_of(path: &usvg::Path) -> [u8; 3] {
    let solid = |paint: &usvg::Paint| match paint {
        usvg::Paint::Color(c) => Some([c.red, c.green, c.blue]),
        _ => None,
    };
    path.stroke()
        .and_then(|s| solid(s.paint()))
        .or_else(|| path.fill().and_then(|f| solid(f.paint())))
        .unwrap_or([0, 0, 0])
}

/// The pens of strokes of these origins, in the order they first appear, and each stroke's
/// pen: by layer if the file has layers (strokes outside every layer share a pen), else by
/// colour.
fn pens_of(origins: &[Origin]) -> (Vec<Pen>, Vec<usize>) {
    let by_layer = origins.iter().any(|o| o.layer.is_some());
    let hex = |c: [u8; 3]| format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
    let mut pens: Vec<Pen> = Vec::new();
    let mut keys: Vec<(Option<String>, Option<[u8; 3]>)> = Vec::new();
    let pen_of = origins
        .iter()
        .map(|o| {
            let key = if by_layer {
                (o.layer.clone(), None)
            } else {
                (None, Some(o.colour))
            };
            match keys.iter().position(|k| *k == key) {
                Some(i) => i,
                None => {
                    keys.push(key);
                    pens.push(Pen {
                        colour: hex(o.colour),
                        layer: if by_layer {
                            Some(o.layer.clone().unwrap_or_else(|| "(no layer)".to_string()))
                        } else {
                            None
                        },
                    });
                    pens.len() - 1
                }
            }
        })
        .collect();
    (pens, pen_of)
}

/// About how many path segments `doc` holds once usvg has expanded it: a path's commands (or
/// half its numbers, whichever is more), a polyline's points, four for a basic shape, a
/// `<use>` its target's (by `href` or `xlink:href`), a path with markers its marker's at
/// every vertex. A `<use>` cycle counts nothing (usvg refuses it).
fn expanded_segments(doc: &usvg::roxmltree::Document<'_>) -> f64 {
    use std::collections::HashMap;
    use usvg::roxmltree::{Node, NodeId};
    let by_id: HashMap<&str, Node<'_, '_>> = doc
        .descendants()
        .filter_map(|n| n.attribute("id").map(|id| (id, n)))
        .collect();
    let target = |value: Option<&str>| -> Option<NodeId> {
        let id = value?.trim().strip_prefix('#')?;
        by_id.get(id).map(|t| t.id())
    };
    fn numbers(text: &str) -> f64 {
        let mut count = 0usize;
        let mut in_number = false;
        for c in text.chars() {
            let part = c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E';
            let starts = c.is_ascii_digit() || c == '.' || c == '-' || c == '+';
            if starts && !in_number {
                count += 1;
            }
            in_number = part || (starts && !in_number);
        }
        count as f64
    }
    fn weight<'a, 'i>(
        node: Node<'a, 'i>,
        doc: &'a usvg::roxmltree::Document<'i>,
        target: &dyn Fn(Option<&str>) -> Option<NodeId>,
        memo: &mut HashMap<NodeId, f64>,
        visiting: &mut Vec<NodeId>,
    ) -> f64 {
        if let Some(w) = memo.get(&node.id()) {
            return *w;
        }
        if visiting.contains(&node.id()) || visiting.len() > 1024 {
            return 0.0;
        }
        visiting.push(node.id());
        let mut own = match node.tag_name().name() {
            "path" => node.attribute("d").map_or(0.0, |d| {
                let commands = d
                    .chars()
                    .filter(|c| "MmLlHhVvCcSsQqTtAaZz".contains(*c))
                    .count();
                (commands as f64).max(numbers(d) / 2.0)
            }),
            "polyline" | "polygon" => node.attribute("points").map_or(0.0, |p| numbers(p) / 2.0),
            "rect" | "circle" | "ellipse" | "line" => 4.0,
            "use" => {
                let href = node
                    .attribute(("http://www.w3.org/1999/xlink", "href"))
                    .or_else(|| node.attribute("href"));
                target(href)
                    .and_then(|id| doc.get_node(id))
                    .map_or(0.0, |t| weight(t, doc, target, memo, visiting))
            }
            _ => 0.0,
        };
        // Markers repeat at the vertices.
        for attribute in ["marker-start", "marker-mid", "marker-end"] {
            let marker = node
                .attribute(attribute)
                .and_then(|v| v.trim().strip_prefix("url(")?.strip_suffix(')'))
                .and_then(|url| target(Some(url)))
                .and_then(|id| doc.get_node(id));
            if let Some(m) = marker {
                own += (own + 1.0) * weight(m, doc, target, memo, visiting);
            }
        }
        let children: f64 = node
            .children()
            .map(|c| weight(c, doc, target, memo, visiting))
            .sum();
        visiting.pop();
        let total = own + children;
        memo.insert(node.id(), total);
        total
    }
    let mut memo = HashMap::new();
    weight(doc.root(), doc, &target, &mut memo, &mut Vec::new())
}

/// A count over its limit.
#[derive(Debug)]
struct Budget {
    what: &'static str,
    count: usize,
    limit: usize,
    flag: &'static str,
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {} is over the limit of {} ({})",
            self.count, self.what, self.limit, self.flag
        )
    }
}

impl Budget {
    fn at(self, path: &std::path::Path) -> SvgError {
        SvgError::TooLarge {
            path: path.display().to_string(),
            message: self.to_string(),
        }
    }
}

/// Every visible path's segments, refused over the limit.
fn count_segments(tree: &Tree, limits: &SvgLimits) -> Result<usize, Budget> {
    fn count(group: &Group) -> usize {
        group
            .children()
            .iter()
            .map(|node| match node {
                Node::Group(child) => count(child),
                Node::Path(path) if path.is_visible() => path.data().verbs().len(),
                _ => 0,
            })
            .sum()
    }
    let segments = count(tree.root());
    if segments > limits.max_segments {
        return Err(Budget {
            what: "path segments",
            count: segments,
            limit: limits.max_segments,
            flag: "raise it with --max-segments",
        });
    }
    Ok(segments)
}

/// Every visible path flattened, with where each stroke came from.
fn flatten(
    tree: &Tree,
    layers: &Layers,
    tolerance: f64,
    limits: &SvgLimits,
) -> Result<(Vec<Vec<Point2>>, Vec<Origin>), Budget> {
    let mut out = Walk {
        tolerance: tolerance.max(1e-6),
        layers,
        strokes: Vec::new(),
        origins: Vec::new(),
        points: 0,
        max_points: limits.max_points,
    };
    walk(tree.root(), None, &mut out)?;
    Ok((out.strokes, out.origins))
}

/// What [`walk`] collects, and its settings.
struct Walk<'a> {
    tolerance: f64,
    layers: &'a Layers,
    strokes: Vec<Vec<Point2>>,
    origins: Vec<Origin>,
    points: usize,
    max_points: usize,
}

/// Reads an SVG file into strokes flattened within `tolerance_m` of the curves *on the
/// board*, once `pipeline` has fitted them: a coarse pass (1 user unit) finds the fit scale,
/// which turns the board tolerance into user units for the pass that is kept. The file is
/// read and parsed once.
pub fn load_fitted(
    path: &std::path::Path,
    pipeline: &crate::drawing::Pipeline,
    tolerance_m: f64,
    limits: &SvgLimits,
) -> Result<Vec<Vec<Point2>>, SvgError> {
    Ok(load_fitted_pens(path, pipeline, tolerance_m, limits)?.strokes)
}

/// An SVG's strokes and its pens.
#[derive(Clone, Debug, PartialEq)]
pub struct PenStrokes {
    /// The strokes, in the file's order (SVG user units, y down).
    pub strokes: Vec<Vec<Point2>>,
    /// Each stroke's pen, an index into `pens`.
    pub pen_of: Vec<usize>,
    /// The pens in the order they first appear: the file's Inkscape layers, or its colours.
    pub pens: Vec<Pen>,
}

impl PenStrokes {
    /// Only the strokes of the pen `name` names ([`Pen::is`]), with the frame of the whole
    /// drawing (all pens' strokes' bounds) to fit them by, so that they land where they are
    /// among the others; `Err` lists the pens there are.
    #[allow(clippy::type_complexity)]
    pub fn only(self, name: &str) -> Result<(PenStrokes, Option<(Point2, Point2)>), String> {
        let frame = crate::drawing::Drawing::new(self.strokes.clone()).bounds();
        let Some(chosen) = self.pens.iter().position(|p| p.is(name)) else {
            let pens: Vec<String> = self.pens.iter().map(ToString::to_string).collect();
            return Err(format!("no such pen; its pens: {}", pens.join(", ")));
        };
        let (strokes, pen_of) = self
            .strokes
            .into_iter()
            .zip(self.pen_of)
            .filter(|(_, p)| *p == chosen)
            .unzip();
        Ok((
            PenStrokes {
                strokes,
                pen_of,
                pens: self.pens,
            },
            frame,
        ))
    }
}

/// [`load_fitted`], with each stroke's pen.
pub fn load_fitted_pens(
    path: &std::path::Path,
    pipeline: &crate::drawing::Pipeline,
    tolerance_m: f64,
    limits: &SvgLimits,
) -> Result<PenStrokes, SvgError> {
    let (tree, layers) = read_tree(path, limits)?;
    let coarse = crate::drawing::Drawing::new(
        flatten(&tree, &layers, 1.0, limits)
            .map_err(|e| e.at(path))?
            .0,
    );
    let scale = match pipeline.scale {
        Some(scale) => scale,
        None => coarse
            .fit_transform(
                pipeline.size_m[0],
                pipeline.size_m[1],
                pipeline.margin_m,
                pipeline.flip_y,
            )
            .map_or(1.0, |(scale, _)| scale),
    };
    let (strokes, origins) =
        flatten(&tree, &layers, tolerance_m / scale, limits).map_err(|e| e.at(path))?;
    let (pens, pen_of) = pens_of(&origins);
    Ok(PenStrokes {
        strokes,
        pen_of,
        pens,
    })
}

/// Flattens every visible path under `group` (in `layer`) into `out`, counting its points
/// against its budget after every segment (a cubic adds at most 65,536).
fn walk(group: &Group, layer: Option<&str>, out: &mut Walk<'_>) -> Result<(), Budget> {
    let tolerance = out.tolerance;
    for node in group.children() {
        match node {
            Node::Group(child) => {
                let inner = out.layers.get(child.id()).map(String::as_str).or(layer);
                walk(child, inner, out)?;
            }
            Node::Path(path) if path.is_visible() => {
                let origin = Origin {
                    layer: layer.map(str::to_string),
                    colour: colour_of(path),
                };
                let ts = path.abs_transform();
                let map = |p: Point| {
                    let mut q = p;
                    ts.map_point(&mut q);
                    [f64::from(q.x), f64::from(q.y)]
                };
                let mut current: Vec<Point2> = Vec::new();
                let mut last = Point::zero();
                let mut start = Point::zero();
                let flush = |current: &mut Vec<Point2>, out: &mut Walk<'_>| {
                    if current.len() >= 2 {
                        out.strokes.push(std::mem::take(current));
                        out.origins.push(origin.clone());
                    } else {
                        current.clear();
                    }
                };
                for segment in path.data().segments() {
                    let before = current.len();
                    match segment {
                        PathSegment::MoveTo(a) => {
                            flush(&mut current, out);
                            current.push(map(a));
                            start = a;
                            last = a;
                        }
                        PathSegment::LineTo(a) => {
                            current.push(map(a));
                            last = a;
                        }
                        PathSegment::QuadTo(c, a) => {
                            // Elevate to a cubic: c1 = p0 + 2/3 (c − p0), c2 = a + 2/3 (c − a).
                            let p0 = map(last);
                            let (c, a2) = (map(c), map(a));
                            let c1 = [
                                p0[0] + 2.0 / 3.0 * (c[0] - p0[0]),
                                p0[1] + 2.0 / 3.0 * (c[1] - p0[1]),
                            ];
                            let c2 = [
                                a2[0] + 2.0 / 3.0 * (c[0] - a2[0]),
                                a2[1] + 2.0 / 3.0 * (c[1] - a2[1]),
                            ];
                            flatten_cubic(p0, c1, c2, a2, tolerance, 0, &mut current);
                            last = a;
                        }
                        PathSegment::CubicTo(c1, c2, a) => {
                            flatten_cubic(
                                map(last),
                                map(c1),
                                map(c2),
                                map(a),
                                tolerance,
                                0,
                                &mut current,
                            );
                            last = a;
                        }
                        PathSegment::Close => {
                            current.push(map(start));
                            last = start;
                        }
                    }
                    out.points += current.len().saturating_sub(before);
                    if out.points > out.max_points {
                        return Err(Budget {
                            what: "flattened points",
                            count: out.points,
                            limit: out.max_points,
                            flag: "raise it with --max-points, or a larger --tolerance-mm",
                        });
                    }
                }
                flush(&mut current, out);
            }
            _ => {}
        }
    }
    Ok(())
}

/// Appends the flattened cubic (without its start point): subdivides at the middle until the
/// control points are within `tolerance` of the chord (the curve then is too).
fn flatten_cubic(
    p0: Point2,
    p1: Point2,
    p2: Point2,
    p3: Point2,
    tolerance: f64,
    depth: u32,
    out: &mut Vec<Point2>,
) {
    let flat = crate::drawing::segment_distance(&p1, &p0, &p3)
        .max(crate::drawing::segment_distance(&p2, &p0, &p3));
    if flat <= tolerance || depth >= 16 {
        out.push(p3);
        return;
    }
    let mid = |a: Point2, b: Point2| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let (p01, p12, p23) = (mid(p0, p1), mid(p1, p2), mid(p2, p3));
    let (p012, p123) = (mid(p01, p12), mid(p12, p23));
    let m = mid(p012, p123);
    flatten_cubic(p0, p01, p012, m, tolerance, depth + 1, out);
    flatten_cubic(m, p123, p23, p3, tolerance, depth + 1, out);
}
