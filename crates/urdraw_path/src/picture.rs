//! Pictures to strokes, in pixel coordinates (y down). Edges: PNG or JPEG → grayscale → binary
//! threshold (Otsu by default) → Canny edges → thinned to one pixel → linked polylines
//! ([`crate::trace`]) → smoothed by a short moving average ([`smooth`]). Tone: hatching or
//! stippling of the darkness ([`crate::tone`]); [`styled_strokes`] chooses.

use image::GrayImage;

use crate::drawing::{FitError, Pipeline, Point2};
use crate::tone::{self, HatchOptions, StippleOptions, ToneError};
use crate::trace::{EdgeMap, thin, trace};

/// How far beside the band's region a hatch's join between two lines may pass, m on the
/// board.
pub const HATCH_JOIN_TOLERANCE_M: f64 = 0.1e-3;

/// What of a picture is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// The outlines of its dark shapes ([`strokes`]).
    Edges(PictureOptions),
    /// Its tone as hatching ([`tone::hatch`]), the lines `pitch_m` apart on the board.
    Hatch {
        /// Bands of darkness.
        levels: usize,
        /// Line spacing on the board, m.
        pitch_m: f64,
        /// Blur first, σ in pixels (0: none).
        blur_px: f64,
    },
    /// Its tone as stippling ([`tone::stipple`]).
    Stipple(StippleOptions),
}

/// A picture's strokes in `style` (pixel coordinates) and the pipeline that places them:
/// for tone, `pipeline` with the picture's frame fitted (so that the hatching's pitch, worked
/// out at that scale, is the one drawn) and no merging (a hatch's serpentines are already
/// joined inside its bands, and a stipple's dots stay taps); a hatch is not simplified either
/// (its lines and joins are exact straight pieces). At most `max_strokes` strokes
/// and `max_points` points.
pub fn styled_strokes(
    gray: &GrayImage,
    style: &Style,
    pipeline: &Pipeline,
    max_strokes: usize,
    max_points: usize,
) -> Result<(Vec<Vec<Point2>>, Pipeline), PictureError> {
    let frame = (
        [0.0, 0.0],
        [f64::from(gray.width()), f64::from(gray.height())],
    );
    let toned = Pipeline {
        frame: Some(frame),
        merge_gap_m: 0.0,
        ..*pipeline
    };
    match *style {
        Style::Edges(options) => Ok((strokes(gray, &options)?, *pipeline)),
        Style::Hatch {
            levels,
            pitch_m,
            blur_px,
        } => {
            if !(pitch_m.is_finite() && pitch_m > 0.0) {
                return Err(PictureError::Pitch { pitch_m });
            }
            let m_per_px = toned.scale_for(frame).ok_or(FitError::NoRoom {
                size_m: pipeline.size_m,
                margin_m: pipeline.margin_m,
            })?;
            let options = HatchOptions {
                levels,
                pitch_px: pitch_m / m_per_px,
                blur_px,
                join_tolerance_px: HATCH_JOIN_TOLERANCE_M / m_per_px,
            };
            // The lines and joins are exact: nothing to simplify.
            let lines = Pipeline {
                simplify_m: 0.0,
                ..toned
            };
            Ok((tone::hatch(gray, &options, max_strokes, max_points)?, lines))
        }
        Style::Stipple(options) => Ok((tone::stipple(gray, &options, max_strokes)?, toned)),
    }
}

/// How a picture becomes edges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PictureOptions {
    /// The binary threshold (0–255); `None` chooses it by Otsu's method.
    pub threshold: Option<u8>,
    /// Canny's low hysteresis threshold on the gradient magnitude (default 50).
    pub canny_low: f32,
    /// Half-width of the moving average that smooths each traced edge, pixels (default 3;
    /// 0 keeps the pixel staircase). A traced edge steps pixel by pixel; unsmoothed, a
    /// circle becomes a chain of 45° corners the pen must slow down for.
    pub smooth_px: usize,
    /// Canny's high hysteresis threshold (default 100).
    pub canny_high: f32,
}

impl Default for PictureOptions {
    fn default() -> Self {
        Self {
            threshold: None,
            canny_low: 50.0,
            smooth_px: 3,
            canny_high: 100.0,
        }
    }
}

/// Why a picture cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PictureError {
    /// The file could not be opened or decoded.
    #[error("cannot read picture {path}: {source}")]
    Decode {
        /// The file.
        path: String,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// The picture has more pixels than allowed.
    #[error(
        "picture {path} is {width} × {height} pixels, over the limit of {max_pixels} (raise it with --max-pixels)"
    )]
    TooLarge {
        /// The file.
        path: String,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// The limit.
        max_pixels: u64,
    },
    /// A hatch pitch that is not a positive number.
    #[error("--pitch-mm must be a positive number, got {}", pitch_m * 1e3)]
    Pitch {
        /// The pitch, m.
        pitch_m: f64,
    },
    /// The tone cannot be drawn.
    #[error(transparent)]
    Tone(#[from] ToneError),
    /// The picture's frame does not fit the rectangle.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// Canny thresholds out of order, not positive or not finite.
    #[error("Canny thresholds must satisfy 0 < low <= high, got low {low}, high {high}")]
    Thresholds {
        /// Low.
        low: f32,
        /// High.
        high: f32,
    },
}

/// A picture's bytes: a file or standard input.
trait ReadSeek: std::io::BufRead + std::io::Seek {}
impl<T: std::io::BufRead + std::io::Seek> ReadSeek for T {}

/// The most pixels [`load_gray`] decodes unless told otherwise (16 MP: 4000 × 4000).
pub const DEFAULT_MAX_PIXELS: u64 = 16_000_000;

/// The most pixels (width × height) a picture may have by default.
pub const MAX_PIXELS: u64 = 16_000_000;

/// Reads a PNG or JPEG (`-`: standard input) as 8-bit grayscale, at most `max_pixels` of them: the size is read
/// from the file's header first, so a small file that decodes to a huge picture (a
/// decompression bomb) is refused before anything is allocated, and the decoder is held to
/// that size.
pub fn load_gray(path: &std::path::Path, max_pixels: u64) -> Result<GrayImage, PictureError> {
    let decode = |source| PictureError::Decode {
        path: path.display().to_string(),
        source,
    };
    // `-`: standard input, read whole (at most a 16-bit-per-channel RGBA picture of
    // `max_pixels`, the most an uncompressed one can need) and decoded from memory.
    let stdin = if crate::input::is_stdin(path) {
        Some(
            crate::input::read_stdin(max_pixels.saturating_mul(8).saturating_add(1 << 20))
                .map_err(|e| decode(image::ImageError::IoError(e)))?,
        )
    } else {
        None
    };
    let open = || -> Result<image::ImageReader<Box<dyn ReadSeek + '_>>, PictureError> {
        let source: Box<dyn ReadSeek + '_> = match &stdin {
            Some(bytes) => Box::new(std::io::Cursor::new(bytes.as_slice())),
            None => Box::new(std::io::BufReader::new(
                std::fs::File::open(path).map_err(|e| decode(image::ImageError::IoError(e)))?,
            )),
        };
        image::ImageReader::new(source)
            .with_guessed_format()
            .map_err(|e| decode(image::ImageError::IoError(e)))
    };
    let (width, height) = open()?.into_dimensions().map_err(decode)?;
    if u64::from(width) * u64::from(height) > max_pixels {
        return Err(PictureError::TooLarge {
            path: path.display().to_string(),
            width,
            height,
            max_pixels,
        });
    }
    let mut reader = open()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    reader.limits(limits);
    reader.decode().map(|img| img.to_luma8()).map_err(decode)
}

/// The binary image (0 or 255) and the threshold used.
pub fn binarize(gray: &GrayImage, threshold: Option<u8>) -> (GrayImage, u8) {
    let level = threshold.unwrap_or_else(|| imageproc::contrast::otsu_level(gray));
    let binary =
        imageproc::contrast::threshold(gray, level, imageproc::contrast::ThresholdType::Binary);
    (binary, level)
}

/// Strokes (pixel coordinates, y down) of a grayscale picture.
pub fn strokes(
    gray: &GrayImage,
    options: &PictureOptions,
) -> Result<Vec<Vec<Point2>>, PictureError> {
    let (low, high) = (options.canny_low, options.canny_high);
    // A low threshold of 0 marks every pixel as a weak edge, which imageproc 0.26's hysteresis
    // follows off the image border (a panic): it must be above 0.
    if !(low.is_finite() && high.is_finite() && 0.0 < low && low <= high) {
        return Err(PictureError::Thresholds { low, high });
    }
    let (binary, _) = binarize(gray, options.threshold);
    let edges = imageproc::edges::canny(&binary, low, high);
    let flags: Vec<bool> = edges.as_raw().iter().map(|&v| v > 0).collect();
    let (width, height) = (edges.width() as usize, edges.height() as usize);
    let thinned = thin(&EdgeMap {
        width,
        height,
        edges: &flags,
    });
    let traced = trace(&EdgeMap {
        width,
        height,
        edges: &thinned,
    });
    Ok(traced
        .iter()
        .map(|stroke| smooth(stroke, options.smooth_px))
        .collect())
}

/// `stroke` smoothed by a moving average over `2·half + 1` points applied twice (a
/// triangular kernel: the pixel staircase of a traced edge, whose steps repeat every few
/// pixels, is flattened; a box alone leaves a ripple). Corners — where the stroke turns by
/// more than 50° within `2·half` points either side — are kept: the stroke is smoothed
/// between them, each piece keeping its end points. Around a closed stroke (first point =
/// last) the average wraps; an open one keeps its end points and narrows the window towards
/// them; a short stroke's window is at most an eighth of its points, so that a small loop
/// keeps its shape.
pub fn smooth(stroke: &[Point2], half: usize) -> Vec<Point2> {
    let n = stroke.len();
    let half = half.min(n / 8);
    if half == 0 || n < 3 {
        return stroke.to_vec();
    }
    let closed = stroke[0] == stroke[n - 1];
    let corners = corners(stroke, 2 * half, closed);
    let twice = |piece: &[Point2]| box_average(&box_average(piece, half), half);
    if corners.is_empty() {
        return twice(stroke);
    }
    // Pieces from corner to corner (a loop starts and ends at its first corner; an open
    // stroke also has its two ends).
    let ring = if closed { &stroke[..n - 1] } else { stroke };
    let m = ring.len();
    let mut cuts = corners;
    if !closed {
        cuts.insert(0, 0);
        cuts.push(m - 1);
        cuts.dedup();
    } else {
        cuts.push(cuts[0] + m);
    }
    let mut out: Vec<Point2> = Vec::with_capacity(n);
    for pair in cuts.windows(2) {
        let piece: Vec<Point2> = (pair[0]..=pair[1]).map(|i| ring[i % m]).collect();
        let smoothed = twice(&piece);
        let skip = usize::from(!out.is_empty());
        out.extend(smoothed.into_iter().skip(skip));
    }
    // A traced corner is often cut by a diagonal pixel: the points next to a corner stay
    // as traced too.
    let start = cuts[0];
    for &c in &cuts[..cuts.len() - 1] {
        for i in [c + m - 1, c + 1] {
            let j = (i + m - start) % m;
            if j > 0 && j + 1 < out.len() {
                out[j] = ring[i % m];
            }
        }
    }
    out
}

/// The corners of `stroke`: points where the directions `reach` points back and ahead differ
/// by more than 50°, one per turn (the sharpest of its neighbourhood).
fn corners(stroke: &[Point2], reach: usize, closed: bool) -> Vec<usize> {
    let ring = if closed {
        &stroke[..stroke.len() - 1]
    } else {
        stroke
    };
    let m = ring.len();
    if m < 5 || reach == 0 {
        return Vec::new();
    }
    let at = |i: isize| ring[i.rem_euclid(m as isize) as usize];
    let turn = |i: usize| -> f64 {
        // Near an open stroke's ends, as far as there are points (two at the least).
        let reach = if closed {
            reach
        } else {
            reach.min(i).min(m - 1 - i)
        };
        if reach < 2 {
            return 0.0;
        }
        let (i, r) = (i as isize, reach as isize);
        let (a, p, b) = (at(i - r), at(i), at(i + r));
        let (u, v) = ([p[0] - a[0], p[1] - a[1]], [b[0] - p[0], b[1] - p[1]]);
        let cross = u[0] * v[1] - u[1] * v[0];
        let dot = u[0] * v[0] + u[1] * v[1];
        cross.atan2(dot).abs()
    };
    let turns: Vec<f64> = (0..m).map(turn).collect();
    let limit = 50f64.to_radians();
    (0..m)
        .filter(|&i| {
            turns[i] > limit
                && (1..=reach).all(|k| {
                    let before = turns[(i + m - k) % m];
                    let after = turns[(i + k) % m];
                    turns[i] >= before && turns[i] > after
                })
        })
        .collect()
}

fn box_average(stroke: &[Point2], half: usize) -> Vec<Point2> {
    let n = stroke.len();
    let half = half.min(n / 8);
    if half == 0 || n < 3 {
        return stroke.to_vec();
    }
    let closed = stroke[0] == stroke[n - 1];
    if closed {
        // The distinct points of the loop, averaged cyclically, closed again.
        let ring = &stroke[..n - 1];
        let m = ring.len();
        let half = half.min((m - 1) / 2);
        let mut out: Vec<Point2> = (0..m)
            .map(|i| {
                let mut sum = [0.0, 0.0];
                for k in 0..=2 * half {
                    let p = ring[(i + m + k - half) % m];
                    sum[0] += p[0];
                    sum[1] += p[1];
                }
                let w = (2 * half + 1) as f64;
                [sum[0] / w, sum[1] / w]
            })
            .collect();
        out.push(out[0]);
        return out;
    }
    (0..n)
        .map(|i| {
            let h = half.min(i).min(n - 1 - i);
            let mut sum = [0.0, 0.0];
            for p in &stroke[i - h..=i + h] {
                sum[0] += p[0];
                sum[1] += p[1];
            }
            let w = (2 * h + 1) as f64;
            [sum[0] / w, sum[1] / w]
        })
        .collect()
}
