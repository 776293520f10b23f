//! A picture's tone as strokes, in pixel coordinates (y down, the picture's frame `[0, width]
//! × [0, height]`, pixel `(i, j)` the square `[i, i + 1) × [j, j + 1)`):
//!
//! - [`hatch`]: the darkness (`1 − gray/255`, after an optional Gaussian blur) split into
//!   bands; band `b` of `L` adds parallel lines at its own angle (45°, −45°, 0°, 90°, …, as
//!   the picture is seen) every `pitch`, clipped to where the picture is at least
//!   `(b + ½)/L` dark: cross-hatching whose number of layers is the darkness rounded to `L`
//!   levels. Consecutive lines are joined into serpentines where the join stays in the band's
//!   region, so the pen stays down; stretches shorter than a quarter of the pitch are dropped.
//! - [`stipple`]: dots whose density follows the darkness, placed by weighted Voronoi
//!   relaxation (Secord, "Weighted Voronoi Stippling", NPAR 2002): seeded by sampling the
//!   darkness, then moved to the darkness-weighted centroids of their Voronoi cells (Lloyd's
//!   method) until they settle; darkness under a white cutoff (5%) draws none. Each dot is a
//!   stroke of one point: a tap.
//!
//! Both are bounded: the work grows with the picture's pixels (bounded where it is read) and
//! the lines or dots asked for, and the strokes stop at the caller's budget with an error.

use image::{GrayImage, ImageBuffer, Luma};
use rand::{Rng, SeedableRng, rngs::SmallRng};

use crate::drawing::Point2;

/// The most bands [`hatch`] draws (one angle each).
pub const MAX_LEVELS: usize = 8;

/// The bands' angles, degrees counter-clockwise from the picture's x axis as it is seen (y
/// up): the first three cross-hatch, the rest fill in between.
pub const HATCH_ANGLES_DEG: [f64; MAX_LEVELS] = [45.0, -45.0, 0.0, 90.0, 22.5, -67.5, -22.5, 67.5];

/// The most darkness samples [`hatch`] takes (a few seconds of work): the lines per band
/// times the samples per line times the bands.
pub const MAX_HATCH_SAMPLES: f64 = 4e8;

/// The largest Gaussian blur, pixels (its kernel is six of them wide).
pub const MAX_BLUR_PX: f64 = 200.0;

/// How a picture's darkness becomes hatching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HatchOptions {
    /// Bands of darkness, one line angle each (1 to [`MAX_LEVELS`]).
    pub levels: usize,
    /// Line spacing, pixels.
    pub pitch_px: f64,
    /// Gaussian blur of the darkness first, σ in pixels (0: none).
    pub blur_px: f64,
    /// How far beside the band's region a join between two lines may pass, pixels (the
    /// lines' ends are on its edge, a staircase of the picture's grey levels).
    pub join_tolerance_px: f64,
}

/// How a picture's darkness becomes dots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StippleOptions {
    /// The number of dots.
    pub dots: usize,
    /// Gaussian blur of the darkness first, σ in pixels (0: none).
    pub blur_px: f64,
    /// The most relaxation steps (it stops earlier once no dot moves a hundredth of their
    /// mean spacing).
    pub iterations: usize,
    /// The random seed of the first placement (the result is the same for the same seed).
    pub seed: u64,
    /// Darkness below this counts as white (a scan's or a photograph's near-white
    /// background would otherwise draw a sprinkle of dots over all of it), 0–1.
    pub white_cutoff: f64,
}

impl Default for StippleOptions {
    fn default() -> Self {
        Self {
            dots: 3000,
            blur_px: 0.0,
            iterations: 60,
            seed: 0x5EC0_2D02,
            white_cutoff: 0.05,
        }
    }
}

/// Why a picture's tone cannot be drawn.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ToneError {
    /// Levels outside 1 to [`MAX_LEVELS`].
    #[error("levels must be 1 to {MAX_LEVELS}, got {levels}")]
    Levels {
        /// The levels asked for.
        levels: usize,
    },
    /// A line pitch that is not a positive number.
    #[error("the hatch pitch must be a positive number, got {pitch_px} pixels")]
    Pitch {
        /// The pitch, pixels.
        pitch_px: f64,
    },
    /// A blur that is negative, not finite or too wide.
    #[error("the blur must be 0 to {MAX_BLUR_PX} pixels, got {blur_px}")]
    Blur {
        /// The blur, pixels.
        blur_px: f64,
    },
    /// A pitch so fine for the picture's size that the hatching would take too long.
    #[error(
        "hatching every {pitch_px:.3} pixels would take {samples:.3e} samples, over {MAX_HATCH_SAMPLES:.0e}: raise the pitch or use a smaller picture"
    )]
    Work {
        /// The samples it would take.
        samples: f64,
        /// The pitch, pixels.
        pitch_px: f64,
    },
    /// No dots asked for.
    #[error("dots must be at least 1, got {dots}")]
    Dots {
        /// The dots asked for.
        dots: usize,
    },
    /// A picture with nothing dark in it (or no pixel at all).
    #[error("the picture has no dark pixel to stipple")]
    Blank,
    /// More strokes or points than the budget.
    #[error("the {what} are over {max} (raise it with {flag})")]
    Budget {
        /// What was counted.
        what: &'static str,
        /// The budget.
        max: usize,
        /// The flag that raises it.
        flag: &'static str,
    },
}

/// A picture's darkness, `1 − gray/255`, sampled bilinearly between pixel centres.
struct Darkness {
    width: usize,
    height: usize,
    values: Vec<f32>,
}

impl Darkness {
    fn new(gray: &GrayImage, blur_px: f64) -> Result<Self, ToneError> {
        if !(blur_px.is_finite() && (0.0..=MAX_BLUR_PX).contains(&blur_px)) {
            return Err(ToneError::Blur { blur_px });
        }
        let (width, height) = (gray.width(), gray.height());
        if width == 0 || height == 0 {
            return Err(ToneError::Blank);
        }
        let dark: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(width, height, |x, y| {
            Luma([1.0 - f32::from(gray.get_pixel(x, y).0[0]) / 255.0])
        });
        let dark = if blur_px > 0.0 {
            imageproc::filter::gaussian_blur_f32(&dark, blur_px as f32)
        } else {
            dark
        };
        Ok(Self {
            width: width as usize,
            height: height as usize,
            values: dark.into_raw(),
        })
    }

    /// The darkness at `(x, y)`, pixel coordinates (bilinear between centres, the border
    /// pixels' values out to the frame's edge).
    fn at(&self, x: f64, y: f64) -> f64 {
        let (w, h) = (self.width, self.height);
        let fx = (x - 0.5).clamp(0.0, (w - 1) as f64);
        let fy = (y - 0.5).clamp(0.0, (h - 1) as f64);
        let (i, j) = (fx as usize, fy as usize);
        let (i1, j1) = ((i + 1).min(w - 1), (j + 1).min(h - 1));
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let v = |i: usize, j: usize| f64::from(self.values[j * w + i]);
        let top = v(i, j) * (1.0 - tx) + v(i1, j) * tx;
        let bottom = v(i, j1) * (1.0 - tx) + v(i1, j1) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}

/// The strokes' and points' budgets of a tone, and what has been spent.
struct Budget {
    max_strokes: usize,
    max_points: usize,
    strokes: usize,
    points: usize,
}

impl Budget {
    fn spend(&mut self, points: usize) -> Result<(), ToneError> {
        self.strokes += 1;
        self.points += points;
        if self.strokes > self.max_strokes {
            return Err(ToneError::Budget {
                what: "strokes",
                max: self.max_strokes,
                flag: "--max-strokes",
            });
        }
        self.points_fit(0)
    }

    /// Whether `more` points on top of those spent stay within the points' budget.
    fn points_fit(&self, more: usize) -> Result<(), ToneError> {
        if self.points + more > self.max_points {
            return Err(ToneError::Budget {
                what: "points",
                max: self.max_points,
                flag: "--max-points",
            });
        }
        Ok(())
    }
}

/// One line's stretch inside a band's region: from `s0` to `s1` along the line's direction.
#[derive(Clone, Copy, Debug)]
struct Run {
    s0: f64,
    s1: f64,
}

/// The hatching of `gray` (see the module's description), at most `max_strokes` strokes of
/// `max_points` points in all.
pub fn hatch(
    gray: &GrayImage,
    options: &HatchOptions,
    max_strokes: usize,
    max_points: usize,
) -> Result<Vec<Vec<Point2>>, ToneError> {
    let levels = options.levels;
    if !(1..=MAX_LEVELS).contains(&levels) {
        return Err(ToneError::Levels { levels });
    }
    let pitch = options.pitch_px;
    if !(pitch.is_finite() && pitch > 0.0) {
        return Err(ToneError::Pitch { pitch_px: pitch });
    }
    let dark = Darkness::new(gray, options.blur_px)?;
    let (w, h) = (dark.width as f64, dark.height as f64);
    // Along each line, samples every half pixel (or closer for a fine pitch), each crossing
    // of the band's threshold then found by bisection to a 4096th of a step. The samples are
    // counted before any is taken.
    let step = 0.5_f64.min(pitch / 4.0);
    // A stretch shorter than a quarter of the pitch is a speck, not a line.
    let min_run = (pitch / 4.0).max(0.25);
    let diagonal = w.hypot(h);
    let samples = levels as f64 * (diagonal / pitch + 1.0) * (diagonal / step + 1.0);
    if samples > MAX_HATCH_SAMPLES {
        return Err(ToneError::Work {
            samples,
            pitch_px: pitch,
        });
    }
    let mut budget = Budget {
        max_strokes,
        max_points,
        strokes: 0,
        points: 0,
    };
    let mut strokes: Vec<Vec<Point2>> = Vec::new();
    let centre = [w / 2.0, h / 2.0];
    for (band, angle_deg) in HATCH_ANGLES_DEG.iter().take(levels).enumerate() {
        let threshold = (band as f64 + 0.5) / levels as f64;
        let theta = angle_deg.to_radians();
        // Seen with y up; in pixels y points down.
        let u = [theta.cos(), -theta.sin()];
        let n = [-u[1], u[0]];
        let half = diagonal / 2.0;
        let count = (half / pitch).floor() as i64;
        // The point of line `k` at `s` along it.
        let at = |k: i64, s: f64| -> Point2 {
            let c = k as f64 * pitch;
            [
                centre[0] + n[0] * c + u[0] * s,
                centre[1] + n[1] * c + u[1] * s,
            ]
        };
        let inside = |p: Point2| dark.at(p[0], p[1]) >= threshold;
        // Every run becomes two points of a stroke: the runs are held to the points' budget
        // as they are found, before the band's serpentines are made of them.
        let mut lines: Vec<(i64, Vec<Run>)> = Vec::new();
        let mut runs = 0;
        for k in -count..=count {
            let on_line = runs_on_line(&at, k, half, step, min_run, w, h, &inside);
            runs += on_line.len();
            budget.points_fit(2 * runs)?;
            lines.push((k, on_line));
        }
        let join = Join {
            pitch,
            step,
            tolerance: options.join_tolerance_px.max(0.0),
        };
        strokes.extend(serpentines(&lines, &at, &join, &inside, &mut budget)?);
    }
    Ok(strokes)
}

/// The runs of line `k` inside the region (`inside`) and the frame `[0, w] × [0, h]`, in order
/// along it; runs shorter than `min_run` are dropped (specks).
#[allow(clippy::too_many_arguments)]
fn runs_on_line(
    at: &impl Fn(i64, f64) -> Point2,
    k: i64,
    half: f64,
    step: f64,
    min_run: f64,
    w: f64,
    h: f64,
    inside: &impl Fn(Point2) -> bool,
) -> Vec<Run> {
    // The stretch of the line inside the frame (Liang–Barsky against the rectangle).
    let p0 = at(k, 0.0);
    let dir = [at(k, 1.0)[0] - p0[0], at(k, 1.0)[1] - p0[1]];
    let (mut lo, mut hi) = (-half, half);
    for (p, d, max) in [(p0[0], dir[0], w), (p0[1], dir[1], h)] {
        if d.abs() < 1e-12 {
            if p < 0.0 || p > max {
                return Vec::new();
            }
            continue;
        }
        let (a, b) = ((0.0 - p) / d, (max - p) / d);
        lo = lo.max(a.min(b));
        hi = hi.min(a.max(b));
    }
    if hi - lo <= 0.0 {
        return Vec::new();
    }
    let crossing = |mut a: f64, mut b: f64, a_in: bool| -> f64 {
        // a is on the `a_in` side, b on the other.
        for _ in 0..12 {
            let m = 0.5 * (a + b);
            if inside(at(k, m)) == a_in {
                a = m;
            } else {
                b = m;
            }
        }
        if a_in { a } else { b }
    };
    let mut runs = Vec::new();
    let samples = ((hi - lo) / step).ceil().max(1.0) as usize;
    let mut start: Option<f64> = None;
    let mut prev_s = lo;
    let mut prev_in = false;
    for i in 0..=samples {
        let s = lo + (hi - lo) * i as f64 / samples as f64;
        let now_in = inside(at(k, s));
        if i == 0 {
            if now_in {
                start = Some(s);
            }
        } else if now_in != prev_in {
            let edge = crossing(prev_s, s, prev_in);
            if now_in {
                start = Some(edge);
            } else if let Some(s0) = start.take() {
                runs.push(Run { s0, s1: edge });
            }
        }
        prev_s = s;
        prev_in = now_in;
    }
    if let Some(s0) = start {
        runs.push(Run { s0, s1: hi });
    }
    runs.retain(|r| r.s1 - r.s0 >= min_run);
    runs
}

/// How lines are joined: within two pitches along them, the join sampled every `step` and
/// inside the region but for `tolerance` at its ends (pixels).
struct Join {
    pitch: f64,
    step: f64,
    tolerance: f64,
}

/// One band's runs joined into serpentines: from a run's end the pen goes on to the next
/// line's run that starts nearest it (within two pitches along the line), back the other way,
/// where the join stays inside the region.
fn serpentines(
    lines: &[(i64, Vec<Run>)],
    at: &impl Fn(i64, f64) -> Point2,
    join: &Join,
    inside: &impl Fn(Point2) -> bool,
    budget: &mut Budget,
) -> Result<Vec<Vec<Point2>>, ToneError> {
    let mut used: Vec<Vec<bool>> = lines.iter().map(|(_, r)| vec![false; r.len()]).collect();
    // Every sample of the join inside the region or `tolerance` beside it (across the
    // join): the region's edge, between the ends of two runs, is a staircase of the
    // picture's 256 grey levels.
    let join_inside = |a: Point2, b: Point2| {
        let length = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if length <= 0.0 {
            return true;
        }
        let across = [
            -(b[1] - a[1]) / length * join.tolerance,
            (b[0] - a[0]) / length * join.tolerance,
        ];
        let n = (length / join.step).ceil().max(1.0) as usize;
        (1..n).all(|i| {
            let t = i as f64 / n as f64;
            let p = [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
            inside(p)
                || inside([p[0] + across[0], p[1] + across[1]])
                || inside([p[0] - across[0], p[1] - across[1]])
        })
    };
    let mut strokes = Vec::new();
    for line in 0..lines.len() {
        for run in 0..lines[line].1.len() {
            if used[line][run] {
                continue;
            }
            used[line][run] = true;
            let (mut l, mut r, mut forward) = (line, run, true);
            let mut stroke: Vec<Point2> = Vec::new();
            loop {
                let (k, runs) = &lines[l];
                let Run { s0, s1 } = runs[r];
                let (from, to) = if forward { (s0, s1) } else { (s1, s0) };
                stroke.push(at(*k, from));
                stroke.push(at(*k, to));
                let Some((k_next, next_runs)) = lines.get(l + 1) else {
                    break;
                };
                // The next line's unused run whose end nearest `to` is within two pitches.
                let candidate = next_runs
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| !used[l + 1][*j])
                    .map(|(j, run)| {
                        let start = if forward { run.s1 } else { run.s0 };
                        (j, start, (start - to).abs())
                    })
                    .filter(|(_, _, gap)| *gap <= 2.0 * join.pitch)
                    .min_by(|a, b| a.2.total_cmp(&b.2));
                let Some((j, start, _)) = candidate else {
                    break;
                };
                if !join_inside(at(*k, to), at(*k_next, start)) {
                    break;
                }
                used[l + 1][j] = true;
                (l, r, forward) = (l + 1, j, !forward);
            }
            budget.spend(stroke.len())?;
            strokes.push(stroke);
        }
    }
    Ok(strokes)
}

/// `dots` dots whose density follows the darkness of `gray` (see the module's description),
/// each a stroke of one point; at most `max_strokes` of them.
pub fn stipple(
    gray: &GrayImage,
    options: &StippleOptions,
    max_strokes: usize,
) -> Result<Vec<Vec<Point2>>, ToneError> {
    let dots = options.dots;
    if dots == 0 {
        return Err(ToneError::Dots { dots });
    }
    if dots > max_strokes {
        return Err(ToneError::Budget {
            what: "dots",
            max: max_strokes,
            flag: "--max-strokes",
        });
    }
    let dark = Darkness::new(gray, options.blur_px)?;
    let (w, h) = (dark.width, dark.height);
    // The relaxation works on a raster of about `CELLS_PER_DOT` cells a dot (at most the
    // picture's pixels): each cell's darkness the mean of the picture's pixels it covers.
    let cells_wanted = (dots as f64 * CELLS_PER_DOT).max(4096.0);
    let factor = ((w * h) as f64 / cells_wanted).sqrt().floor().max(1.0) as usize;
    let (gw, gh) = (w.div_ceil(factor), h.div_ceil(factor));
    let mut weight = vec![0.0_f64; gw * gh];
    let mut covered = vec![0u32; gw * gh];
    let cutoff = options.white_cutoff;
    for y in 0..h {
        for x in 0..w {
            let cell = (y / factor) * gw + x / factor;
            let v = f64::from(dark.values[y * w + x]);
            weight[cell] += if v >= cutoff { v } else { 0.0 };
            covered[cell] += 1;
        }
    }
    for (v, n) in weight.iter_mut().zip(&covered) {
        *v /= f64::from((*n).max(1));
    }
    let total: f64 = weight.iter().sum();
    if total.is_nan() || total <= 1e-9 {
        return Err(ToneError::Blank);
    }
    // Seeded by sampling the darkness: a cell with probability ∝ its darkness, a point
    // uniform in it.
    let mut rng = SmallRng::seed_from_u64(options.seed);
    let mut cumulative = Vec::with_capacity(weight.len());
    let mut sum = 0.0;
    for v in &weight {
        sum += v;
        cumulative.push(sum);
    }
    let cell_size = factor as f64;
    let mut sites: Vec<Point2> = (0..dots)
        .map(|_| {
            let target = rng.random::<f64>() * sum;
            let cell = cumulative
                .partition_point(|&c| c <= target)
                .min(weight.len() - 1);
            let (cx, cy) = ((cell % gw) as f64, (cell / gw) as f64);
            [
                (cx + rng.random::<f64>()) * cell_size,
                (cy + rng.random::<f64>()) * cell_size,
            ]
        })
        .map(|p| [p[0].min(w as f64), p[1].min(h as f64)])
        .collect();
    // Lloyd's method on the weighted raster: every cell's centre goes to its nearest dot, each
    // dot to the weighted centroid of its cells.
    let spacing = ((w * h) as f64 / dots as f64).sqrt();
    let mut mass = vec![0.0_f64; dots];
    let mut moment = vec![[0.0_f64; 2]; dots];
    // The raster's rows in a fixed number of bands, each band's sums on a thread of its own
    // and added in band order: the same dots whatever the machine's cores.
    const BANDS: usize = 8;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(BANDS));
    let band_rows = gh.div_ceil(BANDS);
    for _ in 0..options.iterations {
        let grid = SiteGrid::new(&sites, w as f64, h as f64);
        let sums = |band: usize| -> BandSums {
            let mut mass = vec![0.0_f64; dots];
            let mut moment = vec![[0.0_f64; 2]; dots];
            for cy in band * band_rows..((band + 1) * band_rows).min(gh) {
                for cx in 0..gw {
                    let v = weight[cy * gw + cx];
                    if v <= 0.0 {
                        continue;
                    }
                    let p = [
                        ((cx as f64 + 0.5) * cell_size).min(w as f64),
                        ((cy as f64 + 0.5) * cell_size).min(h as f64),
                    ];
                    let i = grid.nearest(&sites, p);
                    mass[i] += v;
                    moment[i][0] += v * p[0];
                    moment[i][1] += v * p[1];
                }
            }
            (mass, moment)
        };
        let mut banded: Vec<Option<BandSums>> = vec![None; BANDS];
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..threads)
                .map(|t| {
                    let sums = &sums;
                    scope.spawn(move || {
                        (t..BANDS)
                            .step_by(threads)
                            .map(|band| (band, sums(band)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for worker in workers {
                // A worker that panicked leaves its bands empty: they count nothing.
                for (band, result) in worker.join().unwrap_or_default() {
                    banded[band] = Some(result);
                }
            }
        });
        mass.iter_mut().for_each(|m| *m = 0.0);
        moment.iter_mut().for_each(|m| *m = [0.0, 0.0]);
        for (band_mass, band_moment) in banded.into_iter().flatten() {
            for i in 0..dots {
                mass[i] += band_mass[i];
                moment[i][0] += band_moment[i][0];
                moment[i][1] += band_moment[i][1];
            }
        }
        let mut moved: f64 = 0.0;
        for (i, site) in sites.iter_mut().enumerate() {
            if mass[i] > 0.0 {
                let next = [moment[i][0] / mass[i], moment[i][1] / mass[i]];
                moved = moved.max((next[0] - site[0]).hypot(next[1] - site[1]));
                *site = next;
            }
        }
        if moved < 0.01 * spacing {
            break;
        }
    }
    Ok(sites.into_iter().map(|p| vec![p]).collect())
}

/// One band of rows' darkness per dot and its moment: what Lloyd's step sums.
type BandSums = (Vec<f64>, Vec<[f64; 2]>);

/// Raster cells a stippled dot's Voronoi cell is made of, about: enough for its centroid to
/// move smoothly, few enough for 3,000 dots on a large picture in a second.
const CELLS_PER_DOT: f64 = 60.0;

/// The dots in buckets of a uniform grid (about two a bucket), for nearest-dot queries.
struct SiteGrid {
    cell: f64,
    columns: usize,
    rows: usize,
    /// Bucket `b`'s dots are `order[start[b]..start[b + 1]]`.
    start: Vec<usize>,
    order: Vec<usize>,
}

impl SiteGrid {
    fn new(sites: &[Point2], width: f64, height: f64) -> Self {
        let cell = ((width * height) / (sites.len() as f64 / 2.0))
            .sqrt()
            .max(1e-6);
        let columns = ((width / cell).ceil() as usize).max(1);
        let rows = ((height / cell).ceil() as usize).max(1);
        let bucket = |p: &Point2| -> usize {
            let c = ((p[0] / cell) as usize).min(columns - 1);
            let r = ((p[1] / cell) as usize).min(rows - 1);
            r * columns + c
        };
        let mut start = vec![0usize; columns * rows + 1];
        for p in sites {
            start[bucket(p) + 1] += 1;
        }
        for b in 0..columns * rows {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut order = vec![0usize; sites.len()];
        for (i, p) in sites.iter().enumerate() {
            let b = bucket(p);
            order[fill[b]] = i;
            fill[b] += 1;
        }
        Self {
            cell,
            columns,
            rows,
            start,
            order,
        }
    }

    /// The index of the dot nearest `p`: rings of buckets outward until the next ring is
    /// further than the best found.
    fn nearest(&self, sites: &[Point2], p: Point2) -> usize {
        let c0 = ((p[0] / self.cell).max(0.0) as usize).min(self.columns - 1);
        let r0 = ((p[1] / self.cell).max(0.0) as usize).min(self.rows - 1);
        let (mut best, mut best_d2) = (0usize, f64::INFINITY);
        for ring in 0..=self.columns.max(self.rows) {
            let reach = crate::rings::reach(ring, self.cell);
            if reach * reach > best_d2 {
                break;
            }
            for b in crate::rings::ring((c0, r0), ring, self.columns, self.rows) {
                for &i in &self.order[self.start[b]..self.start[b + 1]] {
                    let d2 = (sites[i][0] - p[0]).powi(2) + (sites[i][1] - p[1]).powi(2);
                    if d2 < best_d2 || (d2 == best_d2 && i < best) {
                        (best, best_d2) = (i, d2);
                    }
                }
            }
        }
        best
    }
}
