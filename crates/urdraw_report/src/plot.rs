//! Line plots as plain SVG: axes, ticks, legend, optional log scale, horizontal limit lines.
//! Deterministic (fixed formatting), small (at most [`MAX_POINTS`] points per series).

use std::fmt::Write;

/// Series are thinned to at most this many points (min and max of each bucket kept, so
/// spikes survive).
pub const MAX_POINTS: usize = 800;

/// One line.
pub struct Series<'a> {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: &'a str,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

/// A horizontal reference line (a limit).
pub struct HLine {
    /// Its value.
    pub y: f64,
    /// Its label.
    pub label: String,
}

/// The plot's labels and scale.
pub struct Plot<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// X axis label.
    pub x_label: &'a str,
    /// Y axis label.
    pub y_label: &'a str,
    /// Logarithmic y axis (non-positive values are dropped).
    pub log_y: bool,
}

/// A palette for up to eight series.
pub const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];

/// `thin` as the points come, for a series of a known length: the same buckets, the same
/// lowest and highest point of each, without holding the whole series (a long run's series
/// have millions of points).
pub struct Thinner {
    /// Points per bucket (1: every point is kept).
    size: usize,
    /// Points in the current bucket.
    filled: usize,
    bucket: ((f64, f64), (f64, f64)),
    out: Vec<(f64, f64)>,
}

impl Thinner {
    /// A thinner for a series of exactly `len` points.
    pub fn new(len: usize) -> Self {
        let size = if len <= MAX_POINTS {
            1
        } else {
            len.div_ceil(MAX_POINTS / 2)
        };
        Self {
            size,
            filled: 0,
            bucket: ((0.0, 0.0), (0.0, 0.0)),
            out: Vec::with_capacity(len.min(MAX_POINTS + 2)),
        }
    }

    /// The next point.
    pub fn push(&mut self, p: (f64, f64)) {
        if self.size == 1 {
            self.out.push(p);
            return;
        }
        let (lo, hi) = &mut self.bucket;
        if self.filled == 0 {
            (*lo, *hi) = (p, p);
        } else {
            if p.1 < lo.1 {
                *lo = p;
            }
            if p.1 > hi.1 {
                *hi = p;
            }
        }
        self.filled += 1;
        if self.filled == self.size {
            self.close();
        }
    }

    fn close(&mut self) {
        if self.filled > 0 {
            let (lo, hi) = self.bucket;
            if lo.0 <= hi.0 {
                self.out.extend([lo, hi]);
            } else {
                self.out.extend([hi, lo]);
            }
            self.filled = 0;
        }
    }

    /// The thinned series.
    pub fn finish(mut self) -> Vec<(f64, f64)> {
        self.close();
        self.out
    }
}

fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points.to_vec();
    }
    let buckets = MAX_POINTS / 2;
    let size = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for chunk in points.chunks(size) {
        let (mut lo, mut hi) = (chunk[0], chunk[0]);
        for p in chunk {
            if p.1 < lo.1 {
                lo = *p;
            }
            if p.1 > hi.1 {
                hi = *p;
            }
        }
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out
}

fn nice_ticks(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-300);
    let raw = span / count as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (lo / step).ceil() * step;
    (0..=count * 2 + 2)
        .map(|k| first + step * k as f64)
        .take_while(|v| *v <= hi + step * 1e-9)
        .collect()
}

fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The plot as an SVG element (600 × 260 user units, scales to its container).
pub fn line_plot(plot: &Plot<'_>, series: &[Series<'_>], hlines: &[HLine]) -> String {
    let (w, h) = (600.0, 260.0);
    // The legend sits right of the plot, as wide as its longest name (about 6.5 user units a
    // character at font size 11), so that no name is clipped; limit labels go inside the
    // plot, above their lines, where they cannot cover the legend.
    let longest = series
        .iter()
        .map(|s| s.name.chars().count())
        .max()
        .unwrap_or(0);
    let right = (32.0 + 6.5 * longest as f64).clamp(60.0, 200.0);
    let (left, top, bottom) = (62.0, 24.0, 36.0);
    let transform = |y: f64| if plot.log_y { y.log10() } else { y };
    let keep = |y: f64| y.is_finite() && (!plot.log_y || y > 0.0);
    let thinned: Vec<Vec<(f64, f64)>> = series.iter().map(|s| thin(&s.points)).collect();
    let mut xs = thinned
        .iter()
        .flatten()
        .map(|p| p.0)
        .filter(|x| x.is_finite());
    let first_x = xs.next();
    let (mut x0, mut x1) = first_x.map_or((0.0, 1.0), |x| (x, x));
    for x in xs {
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    let ys: Vec<f64> = thinned
        .iter()
        .flatten()
        .map(|p| p.1)
        .chain(hlines.iter().map(|l| l.y))
        .filter(|y| keep(*y))
        .map(transform)
        .collect();
    let (mut y0, mut y1) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(*y), b.max(*y))
        });
    if !y0.is_finite() {
        (y0, y1) = (0.0, 1.0);
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-12 {
        y0 -= 0.5;
        y1 += 0.5;
    } else {
        let pad = 0.05 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
    }
    let px = |x: f64| left + (x - x0) / (x1 - x0) * (w - left - right);
    let py = |y: f64| top + (1.0 - (transform(y) - y0) / (y1 - y0)) * (h - top - bottom);
    let mut svg = String::new();
    let _ = write!(
        svg,
        "<svg class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" font-size=\"11\" font-family=\"sans-serif\">\n<text x=\"{left}\" y=\"15\" font-weight=\"bold\">{}</text>\n",
        escape(plot.title)
    );
    let _ = writeln!(
        svg,
        "<rect x=\"{left}\" y=\"{top}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"#999\"/>",
        w - left - right,
        h - top - bottom
    );
    for t in nice_ticks(x0, x1, 6) {
        let x = px(t);
        let _ = writeln!(
            svg,
            "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/><text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            top,
            h - bottom,
            h - bottom + 14.0,
            label(t)
        );
    }
    let y_ticks: Vec<f64> = if plot.log_y {
        (y0.ceil() as i64..=y1.floor() as i64)
            .map(|e| 10f64.powi(e as i32))
            .collect()
    } else {
        nice_ticks(y0, y1, 5)
    };
    for t in y_ticks {
        let y = py(t);
        let _ = writeln!(
            svg,
            "<line x1=\"{left}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#eee\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            w - right,
            left - 4.0,
            y + 4.0,
            label(t)
        );
    }
    let _ = writeln!(
        svg,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text><text transform=\"translate(12 {:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        (left + w - right) / 2.0,
        h - 6.0,
        escape(plot.x_label),
        (top + h - bottom) / 2.0,
        escape(plot.y_label)
    );
    for l in hlines.iter().filter(|l| keep(l.y)) {
        let y = py(l.y);
        let _ = writeln!(
            svg,
            "<line class=\"limit\" x1=\"{left}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#c00\" stroke-dasharray=\"4 3\"/><text x=\"{:.1}\" y=\"{:.1}\" fill=\"#c00\" text-anchor=\"end\">{}</text>",
            w - right,
            w - right - 4.0,
            // Above the line, or below it when the line is at the top of the plot.
            if y - 4.0 < top + 11.0 {
                y + 12.0
            } else {
                y - 4.0
            },
            escape(&l.label)
        );
    }
    for (k, (s, points)) in series.iter().zip(&thinned).enumerate() {
        let pts: Vec<String> = points
            .iter()
            .filter(|p| p.0.is_finite() && keep(p.1))
            .map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1)))
            .collect();
        let _ = writeln!(
            svg,
            "<polyline class=\"series\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.2\" points=\"{}\"/>",
            s.color,
            pts.join(" ")
        );
        let ly = top + 12.0 + 14.0 * k as f64;
        if ly < h - bottom {
            let _ = writeln!(
                svg,
                "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                w - right + 8.0,
                w - right + 22.0,
                s.color,
                w - right + 26.0,
                ly + 4.0,
                escape(&s.name)
            );
        }
    }
    svg.push_str("</svg>\n");
    svg
}

/// Escapes text for HTML and SVG.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
