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
    /// usvg rejected it.
    #[error("cannot parse SVG {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// usvg's message.
        message: String,
    },
}

/// Reads an SVG file into strokes; `tolerance` is the largest distance (user units) between
/// a curve and its flattened polyline.
pub fn load(path: &std::path::Path, tolerance: f64) -> Result<Vec<Vec<Point2>>, SvgError> {
    let text = std::fs::read_to_string(path).map_err(|source| SvgError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse(&text, tolerance).map_err(|message| SvgError::Parse {
        path: path.display().to_string(),
        message,
    })
}

/// Parses SVG text into strokes (see [`load`]).
pub fn parse(text: &str, tolerance: f64) -> Result<Vec<Vec<Point2>>, String> {
    let tree = Tree::from_str(text, &Options::default()).map_err(|e| e.to_string())?;
    Ok(flatten(&tree, tolerance))
}

fn flatten(tree: &Tree, tolerance: f64) -> Vec<Vec<Point2>> {
    let mut out = Vec::new();
    walk(tree.root(), tolerance.max(1e-6), &mut out);
    out
}

/// Reads an SVG file into strokes flattened within `tolerance_m` of the curves *on the
/// board*, once `pipeline` has fitted them: a coarse pass (1 user unit) finds the fit scale,
/// which turns the board tolerance into user units for the pass that is kept. The file is
/// read and parsed once.
pub fn load_fitted(
    path: &std::path::Path,
    pipeline: &crate::drawing::Pipeline,
    tolerance_m: f64,
) -> Result<Vec<Vec<Point2>>, SvgError> {
    let text = std::fs::read_to_string(path).map_err(|source| SvgError::Io {
        path: path.display().to_string(),
        source,
    })?;
    let tree = Tree::from_str(&text, &Options::default()).map_err(|e| SvgError::Parse {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let coarse = crate::drawing::Drawing::new(flatten(&tree, 1.0));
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
    Ok(flatten(&tree, tolerance_m / scale))
}

fn walk(group: &Group, tolerance: f64, out: &mut Vec<Vec<Point2>>) {
    for node in group.children() {
        match node {
            Node::Group(child) => walk(child, tolerance, out),
            Node::Path(path) if path.is_visible() => {
                let ts = path.abs_transform();
                let map = |p: Point| {
                    let mut q = p;
                    ts.map_point(&mut q);
                    [f64::from(q.x), f64::from(q.y)]
                };
                let mut current: Vec<Point2> = Vec::new();
                let mut last = Point::zero();
                let mut start = Point::zero();
                let flush = |current: &mut Vec<Point2>, out: &mut Vec<Vec<Point2>>| {
                    if current.len() >= 2 {
                        out.push(std::mem::take(current));
                    } else {
                        current.clear();
                    }
                };
                for segment in path.data().segments() {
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
                }
                flush(&mut current, out);
            }
            _ => {}
        }
    }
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
