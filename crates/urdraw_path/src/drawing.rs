//! A drawing: strokes (polylines) in a plane, and the operations of a pen-plotter pipeline —
//! fitting into a rectangle, Ramer–Douglas–Peucker simplification, merging strokes whose ends
//! meet, ordering to minimise pen-up travel, decimation, statistics.
//!
//! Units are whatever the source uses (pixels, SVG user units) until [`Drawing::fit_into`]
//! maps them to board metres.

/// A 2-D point.
pub type Point2 = [f64; 2];

/// Strokes in drawing order; each is drawn pen-down from its first point to its last.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Drawing {
    /// The strokes.
    pub strokes: Vec<Vec<Point2>>,
}

fn dist(a: &Point2, b: &Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Length of a polyline.
pub fn polyline_length(points: &[Point2]) -> f64 {
    // Folded from +0 (`sum` starts at −0, which prints as "-0.0000" for a tap).
    points
        .windows(2)
        .fold(0.0, |length, w| length + dist(&w[0], &w[1]))
}

/// Drawing statistics, in the spirit of vpype's `stat`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Strokes.
    pub strokes: usize,
    /// Points over all strokes.
    pub points: usize,
    /// Total pen-down length (drawing units).
    pub pen_down_length: f64,
    /// Total pen-up travel between consecutive strokes, from `origin` to the first stroke
    /// when one is given (drawing units).
    pub pen_up_length: f64,
}

impl Drawing {
    /// A drawing of the given strokes; strokes with no point are dropped.
    pub fn new(strokes: Vec<Vec<Point2>>) -> Self {
        Self {
            strokes: strokes.into_iter().filter(|s| !s.is_empty()).collect(),
        }
    }

    /// The bounding box `(min, max)`, or `None` for an empty drawing.
    pub fn bounds(&self) -> Option<(Point2, Point2)> {
        let mut it = self.strokes.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        }))
    }

    /// Points over all strokes.
    pub fn point_count(&self) -> usize {
        self.strokes.iter().map(Vec::len).sum()
    }

    /// Statistics; pen-up travel starts at `origin` if given.
    pub fn stats(&self, origin: Option<Point2>) -> Stats {
        let mut pen_up = 0.0;
        let mut previous = origin;
        for s in &self.strokes {
            if let (Some(p), Some(first)) = (previous, s.first()) {
                pen_up += dist(&p, first);
            }
            previous = s.last().copied();
        }
        Stats {
            strokes: self.strokes.len(),
            points: self.point_count(),
            pen_down_length: self
                .strokes
                .iter()
                .fold(0.0, |length, s| length + polyline_length(s)),
            pen_up_length: pen_up,
        }
    }

    /// Applies `p → scale·p + offset` (with y mirrored first when `flip_y`) to every point.
    pub fn transformed(&self, scale: f64, offset: Point2, flip_y: bool) -> Drawing {
        let sy = if flip_y { -1.0 } else { 1.0 };
        Drawing {
            strokes: self
                .strokes
                .iter()
                .map(|s| {
                    s.iter()
                        .map(|p| [scale * p[0] + offset[0], scale * sy * p[1] + offset[1]])
                        .collect()
                })
                .collect(),
        }
    }

    /// The scale and offset that fit this drawing into the rectangle `[0, width] × [0, height]`
    /// less `margin` on every side, keeping the aspect ratio and centring it (y mirrored when
    /// `flip_y`, for sources whose y axis points down, such as images). `None` for an empty
    /// drawing or a rectangle with no room inside its margin.
    pub fn fit_transform(
        &self,
        width: f64,
        height: f64,
        margin: f64,
        flip_y: bool,
    ) -> Option<(f64, Point2)> {
        let (lo, hi) = self.bounds()?;
        fit_box(lo, hi, width, height, margin, flip_y)
    }

    /// Width and height of the bounding box at `scale`, or `None` for an empty drawing.
    pub fn scaled_size(&self, scale: f64) -> Option<(f64, f64)> {
        let (lo, hi) = self.bounds()?;
        Some(((hi[0] - lo[0]) * scale, (hi[1] - lo[1]) * scale))
    }

    /// This drawing fitted into the rectangle (see [`Drawing::fit_transform`]).
    pub fn fit_into(&self, width: f64, height: f64, margin: f64, flip_y: bool) -> Option<Drawing> {
        let (scale, offset) = self.fit_transform(width, height, margin, flip_y)?;
        Some(self.transformed(scale, offset, flip_y))
    }

    /// Ramer–Douglas–Peucker on every stroke: drops points closer than `tolerance` to the
    /// simplified line. End points are kept.
    pub fn simplified(&self, tolerance: f64) -> Drawing {
        Drawing {
            strokes: self.strokes.iter().map(|s| rdp(s, tolerance)).collect(),
        }
    }

    /// Joins strokes whose ends lie within `gap` of each other (reversing strokes as needed),
    /// repeatedly, until no two ends are that close.
    pub fn merged(&self, gap: f64) -> Drawing {
        let mut strokes: Vec<Vec<Point2>> = self.strokes.clone();
        loop {
            let mut joined = false;
            let mut i = 0;
            while i < strokes.len() {
                let mut j = i + 1;
                while j < strokes.len() {
                    let (a_first, a_last) = (strokes[i][0], strokes[i][strokes[i].len() - 1]);
                    let (b_first, b_last) = (strokes[j][0], strokes[j][strokes[j].len() - 1]);
                    let b = if dist(&a_last, &b_first) <= gap {
                        Some(strokes[j].clone())
                    } else if dist(&a_last, &b_last) <= gap {
                        Some(strokes[j].iter().rev().copied().collect())
                    } else if dist(&a_first, &b_last) <= gap {
                        let mut b: Vec<Point2> = strokes[j].clone();
                        b.extend(strokes[i].iter().copied());
                        strokes[i] = b;
                        Some(Vec::new())
                    } else if dist(&a_first, &b_first) <= gap {
                        let mut b: Vec<Point2> = strokes[j].iter().rev().copied().collect();
                        b.extend(strokes[i].iter().copied());
                        strokes[i] = b;
                        Some(Vec::new())
                    } else {
                        None
                    };
                    match b {
                        Some(tail) => {
                            strokes[i].extend(tail);
                            strokes.swap_remove(j);
                            joined = true;
                        }
                        None => j += 1,
                    }
                }
                i += 1;
            }
            if !joined {
                return Drawing { strokes };
            }
        }
    }

    /// Orders the strokes to shorten pen-up travel from `origin`: greedy nearest neighbour
    /// (each stroke may be drawn reversed), then passes of 2-opt (reversing runs of strokes)
    /// and Or-opt (moving a chain of one to three strokes, either way round, to its cheapest
    /// gap) until no move helps or `max_passes` passes are done, then an iterated local
    /// search of kicks and the same moves around them (`crate::order`; none when
    /// `max_passes` is 0). The same strokes always give the same order.
    pub fn ordered(&self, origin: Point2, max_passes: usize) -> Drawing {
        let ends: Vec<(Point2, Point2)> = self
            .strokes
            .iter()
            .filter_map(|s| Some((*s.first()?, *s.last()?)))
            .collect();
        if ends.len() != self.strokes.len() {
            return self.clone();
        }
        let order = crate::order::order(&ends, origin, max_passes);
        Drawing {
            strokes: order
                .iter()
                .map(|&(i, r)| {
                    if r {
                        self.strokes[i].iter().rev().copied().collect()
                    } else {
                        self.strokes[i].clone()
                    }
                })
                .collect(),
        }
    }

    /// Keeps every `n`-th point of each stroke (and always its first and last).
    pub fn decimated(&self, n: usize) -> Drawing {
        if n <= 1 {
            return self.clone();
        }
        Drawing {
            strokes: self
                .strokes
                .iter()
                .map(|s| {
                    let mut out: Vec<Point2> = s.iter().step_by(n).copied().collect();
                    if let (Some(last), Some(kept)) = (s.last(), out.last())
                        && kept != last
                    {
                        out.push(*last);
                    }
                    out
                })
                .collect(),
        }
    }
}

/// The distance from `p` to the segment `[a, b]`.
pub fn segment_distance(p: &Point2, a: &Point2, b: &Point2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - t * dx).powi(2) + (p[1] - a[1] - t * dy).powi(2)).sqrt()
}

/// Ramer–Douglas–Peucker simplification of one polyline (iterative, end points kept).
pub fn rdp(points: &[Point2], tolerance: f64) -> Vec<Point2> {
    if points.len() < 3 {
        return points.to_vec();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0usize, points.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (pa, pb) = (points[a], points[b]);
        // Distance to the segment, not the infinite line: a stroke that doubles back over
        // itself keeps its turning point.
        let mut worst = (0.0, a);
        for (k, p) in points.iter().enumerate().take(b).skip(a + 1) {
            let d = segment_distance(p, &pa, &pb);
            if d > worst.0 {
                worst = (d, k);
            }
        }
        if worst.0 > tolerance {
            keep[worst.1] = true;
            stack.push((a, worst.1));
            stack.push((worst.1, b));
        }
    }
    points
        .iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// The steps from source strokes to an ordered drawing on the board, in order: fit into the
/// board rectangle (keeping the aspect ratio), simplify, merge, order, decimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pipeline {
    /// Board rectangle width and height, m.
    pub size_m: [f64; 2],
    /// Margin inside the rectangle, m.
    pub margin_m: f64,
    /// Mirror y (sources whose y axis points down: images, SVG).
    pub flip_y: bool,
    /// Ramer–Douglas–Peucker tolerance on the board, m (0 = off).
    pub simplify_m: f64,
    /// Join strokes whose ends are closer than this on the board, m (0 = off).
    pub merge_gap_m: f64,
    /// Keep every n-th point (1 = all).
    pub every: usize,
    /// 2-opt passes after greedy ordering (0 = greedy only).
    pub two_opt_passes: usize,
    /// Where the pen starts, board coordinates, m (ordering starts from here).
    pub origin_m: Point2,
    /// A fixed scale, board m per source unit, the drawing centred in the rectangle; `None`
    /// scales it to fill the rectangle inside the margin.
    pub scale: Option<f64>,
    /// The source's own frame `(min, max)`, fitted (or centred) instead of the strokes'
    /// bounds: a picture's rectangle of pixels, so that its tone lands where the picture has
    /// it and its pitch, worked out from [`Pipeline::scale_for`], is the one drawn. `None`:
    /// the strokes' bounds.
    pub frame: Option<(Point2, Point2)>,
}

impl Default for Pipeline {
    fn default() -> Self {
        Self {
            size_m: [0.1, 0.1],
            margin_m: 0.005,
            flip_y: true,
            simplify_m: 0.0001,
            merge_gap_m: 0.0005,
            every: 1,
            two_opt_passes: 20,
            origin_m: [0.0, 0.0],
            scale: None,
            frame: None,
        }
    }
}

/// The scale and offset that fit the box `lo`–`hi` into the rectangle `[0, width] × [0,
/// height]` less `margin` on every side (see [`Drawing::fit_transform`]).
fn fit_box(
    lo: Point2,
    hi: Point2,
    width: f64,
    height: f64,
    margin: f64,
    flip_y: bool,
) -> Option<(f64, Point2)> {
    let (w_in, h_in) = (width - 2.0 * margin, height - 2.0 * margin);
    if !(w_in > 0.0 && h_in > 0.0) {
        return None;
    }
    let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
    let scale = match (w > 0.0, h > 0.0) {
        (true, true) => (w_in / w).min(h_in / h),
        (true, false) => w_in / w,
        (false, true) => h_in / h,
        (false, false) => 1.0,
    };
    Some((scale, centred_offset(lo, hi, scale, width, height, flip_y)))
}

/// The offset that centres the box `lo`–`hi`, scaled by `scale` (y mirrored when `flip_y`),
/// in the rectangle `[0, width] × [0, height]`.
fn centred_offset(
    lo: Point2,
    hi: Point2,
    scale: f64,
    width: f64,
    height: f64,
    flip_y: bool,
) -> Point2 {
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let sy = if flip_y { -1.0 } else { 1.0 };
    [width / 2.0 - scale * cx, height / 2.0 - scale * sy * cy]
}

/// Why a drawing cannot be placed on the board.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// The drawing has no stroke.
    #[error("nothing to draw")]
    Empty,
    /// The rectangle has no room inside its margin.
    #[error(
        "the {:.1} x {:.1} mm rectangle leaves no room inside its {:.1} mm margin",
        size_m[0] * 1e3,
        size_m[1] * 1e3,
        margin_m * 1e3
    )]
    NoRoom {
        /// The rectangle, m.
        size_m: [f64; 2],
        /// The margin, m.
        margin_m: f64,
    },
    /// At a fixed scale the drawing is larger than the room inside the margin.
    #[error(
        "the drawing is {:.1} x {:.1} mm, over the {:.1} x {:.1} mm inside the margins",
        drawing_m[0] * 1e3,
        drawing_m[1] * 1e3,
        room_m[0] * 1e3,
        room_m[1] * 1e3
    )]
    TooLarge {
        /// The drawing's size at the scale, m.
        drawing_m: [f64; 2],
        /// The room inside the margins, m.
        room_m: [f64; 2],
    },
    /// A fixed scale that is not a positive number.
    #[error("the scale {scale} is not a positive number")]
    Scale {
        /// The scale, board m per source unit.
        scale: f64,
    },
}

impl Pipeline {
    /// The room inside the margins, m.
    pub fn room_m(&self) -> [f64; 2] {
        [
            self.size_m[0] - 2.0 * self.margin_m,
            self.size_m[1] - 2.0 * self.margin_m,
        ]
    }

    /// This pipeline at the fixed scale that makes a capital letter `height_m` tall, for text
    /// whose capital height is `cap_height` font units (the text centred on the board).
    pub fn with_cap_height(self, cap_height: f64, height_m: f64) -> Self {
        Self {
            scale: Some(height_m / cap_height),
            ..self
        }
    }

    /// The scale, board m per source unit, at which [`Pipeline::run`] places a source whose
    /// frame (or bounds) is `frame`; `None` where the rectangle has no room inside its margin.
    pub fn scale_for(&self, frame: (Point2, Point2)) -> Option<f64> {
        match self.scale {
            Some(scale) => Some(scale),
            None => fit_box(
                frame.0,
                frame.1,
                self.size_m[0],
                self.size_m[1],
                self.margin_m,
                self.flip_y,
            )
            .map(|(scale, _)| scale),
        }
    }

    /// Runs the pipeline: fit (or place at the fixed scale), simplify, merge, order, decimate.
    pub fn run(&self, source: &Drawing) -> Result<Drawing, FitError> {
        let (width, height) = (self.size_m[0], self.size_m[1]);
        let bounds = source.bounds().ok_or(FitError::Empty)?;
        let (lo, hi) = self.frame.unwrap_or(bounds);
        let room = self.room_m();
        let fitted = match self.scale {
            None => {
                let (scale, offset) = fit_box(lo, hi, width, height, self.margin_m, self.flip_y)
                    .ok_or(FitError::NoRoom {
                        size_m: self.size_m,
                        margin_m: self.margin_m,
                    })?;
                source.transformed(scale, offset, self.flip_y)
            }
            Some(scale) => {
                if !(scale.is_finite() && scale > 0.0) {
                    return Err(FitError::Scale { scale });
                }
                let (w, h) = ((hi[0] - lo[0]) * scale, (hi[1] - lo[1]) * scale);
                if !(w <= room[0] + 1e-12 && h <= room[1] + 1e-12) {
                    return Err(FitError::TooLarge {
                        drawing_m: [w, h],
                        room_m: room,
                    });
                }
                let offset = centred_offset(lo, hi, scale, width, height, self.flip_y);
                source.transformed(scale, offset, self.flip_y)
            }
        };
        let mut d = fitted;
        if self.simplify_m > 0.0 {
            d = d.simplified(self.simplify_m);
        }
        if self.merge_gap_m > 0.0 {
            d = d.merged(self.merge_gap_m);
        }
        d = d.ordered(self.origin_m, self.two_opt_passes);
        Ok(d.decimated(self.every))
    }
}
