//! Cubic splines through or along control points in 3-D (metres), sampled by arc length.
//!
//! - [`bspline_clamped`]: the uniform cubic B-spline with clamped ends (knots of multiplicity
//!   four at both ends, uniform inside). It approximates the control polygon and starts and
//!   ends exactly at the first and last control points.
//! - [`interpolating`]: the natural cubic spline through every control point, parametrised
//!   by chord length (`--through`).

/// A 3-D point, metres.
pub type Point3 = [f64; 3];

/// Why a spline cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplineError {
    /// Too few control points.
    #[error("a cubic spline needs at least 4 control points, got {count}")]
    TooFewPoints {
        /// How many were given.
        count: usize,
    },
    /// A control point with NaN or infinity.
    #[error("control point {index} is not finite: {point:?}")]
    NotFinite {
        /// 1-based index.
        index: usize,
        /// The point.
        point: Point3,
    },
    /// Two consecutive control points coincide (`--through` needs distinct points).
    #[error("control points {index} and {} coincide", index + 1)]
    Coincident {
        /// 1-based index of the first.
        index: usize,
    },
}

fn check(points: &[Point3]) -> Result<(), SplineError> {
    if points.len() < 4 {
        return Err(SplineError::TooFewPoints {
            count: points.len(),
        });
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(SplineError::NotFinite {
            index: i + 1,
            point: points[i],
        });
    }
    Ok(())
}

/// A curve `c(u)`, `u ∈ [0, 1]`.
pub trait Curve {
    /// The point at parameter `u ∈ [0, 1]`.
    fn at(&self, u: f64) -> Point3;
}

/// The clamped uniform cubic B-spline of `control` points.
#[derive(Clone, Debug)]
pub struct BSpline {
    control: Vec<Point3>,
    knots: Vec<f64>,
}

/// Builds the clamped uniform cubic B-spline (at least 4 finite control points).
pub fn bspline_clamped(control: &[Point3]) -> Result<BSpline, SplineError> {
    check(control)?;
    let n = control.len();
    let spans = (n - 3) as f64;
    let mut knots = vec![0.0; 4];
    for k in 1..(n - 3) {
        knots.push(k as f64 / spans);
    }
    knots.extend([1.0; 4]);
    Ok(BSpline {
        control: control.to_vec(),
        knots,
    })
}

impl Curve for BSpline {
    fn at(&self, u: f64) -> Point3 {
        let u = u.clamp(0.0, 1.0);
        let n = self.control.len();
        // The span k with knots[k] ≤ u < knots[k+1], k in 3..n (the last span includes 1).
        let mut k = 3;
        while k + 1 < n && self.knots[k + 1] <= u {
            k += 1;
        }
        // de Boor.
        let mut d: [Point3; 4] = std::array::from_fn(|j| self.control[k - 3 + j]);
        for r in 1..=3 {
            for j in (r..=3).rev() {
                let i = k - 3 + j;
                let denom = self.knots[i + 4 - r] - self.knots[i];
                let alpha = if denom > 0.0 {
                    (u - self.knots[i]) / denom
                } else {
                    0.0
                };
                d[j] = std::array::from_fn(|c| (1.0 - alpha) * d[j - 1][c] + alpha * d[j][c]);
            }
        }
        d[3]
    }
}

/// The natural cubic spline through every point, chord-length parametrised.
#[derive(Clone, Debug)]
pub struct Interpolating {
    t: Vec<f64>,
    points: Vec<Point3>,
    second: Vec<Point3>,
}

/// Builds the interpolating spline (at least 4 finite points, no two consecutive equal).
pub fn interpolating(points: &[Point3]) -> Result<Interpolating, SplineError> {
    check(points)?;
    let n = points.len();
    let mut t = vec![0.0; n];
    for i in 1..n {
        let d = dist3(&points[i - 1], &points[i]);
        if d <= 0.0 {
            return Err(SplineError::Coincident { index: i });
        }
        t[i] = t[i - 1] + d;
    }
    let total = t[n - 1];
    for v in &mut t {
        *v /= total;
    }
    // Natural spline: M_0 = M_{n−1} = 0; tridiagonal system for the interior second
    // derivatives, per coordinate (Thomas algorithm).
    let mut second = vec![[0.0; 3]; n];
    for c in 0..3 {
        let m = n - 2;
        let mut diag = vec![0.0; m];
        let mut upper = vec![0.0; m];
        let mut rhs = vec![0.0; m];
        for k in 0..m {
            let i = k + 1;
            let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
            diag[k] = 2.0 * (h0 + h1);
            upper[k] = h1;
            rhs[k] = 6.0
                * ((points[i + 1][c] - points[i][c]) / h1 - (points[i][c] - points[i - 1][c]) / h0);
        }
        for k in 1..m {
            let h0 = t[k + 1] - t[k];
            let w = h0 / diag[k - 1];
            diag[k] -= w * upper[k - 1];
            rhs[k] -= w * rhs[k - 1];
        }
        let mut x = vec![0.0; m];
        for k in (0..m).rev() {
            let next = if k + 1 < m { upper[k] * x[k + 1] } else { 0.0 };
            x[k] = (rhs[k] - next) / diag[k];
        }
        for k in 0..m {
            second[k + 1][c] = x[k];
        }
    }
    Ok(Interpolating {
        t,
        points: points.to_vec(),
        second,
    })
}

impl Curve for Interpolating {
    fn at(&self, u: f64) -> Point3 {
        let u = u.clamp(0.0, 1.0);
        let n = self.t.len();
        let mut i = 0;
        while i + 2 < n && self.t[i + 1] < u {
            i += 1;
        }
        let h = self.t[i + 1] - self.t[i];
        let a = (self.t[i + 1] - u) / h;
        let b = (u - self.t[i]) / h;
        std::array::from_fn(|c| {
            a * self.points[i][c]
                + b * self.points[i + 1][c]
                + ((a * a * a - a) * self.second[i][c] + (b * b * b - b) * self.second[i + 1][c])
                    * h
                    * h
                    / 6.0
        })
    }
}

fn dist3(a: &Point3, b: &Point3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The most samples a spline may be sampled at by default.
pub const MAX_SAMPLES: usize = 100_000;

/// The spline of `control`: through every point ([`interpolating`], `through`) or along
/// them (the clamped B-spline, [`bspline_clamped`]).
pub fn curve(
    control: &[Point3],
    through: bool,
) -> Result<Box<dyn Curve + Send + Sync>, SplineError> {
    Ok(if through {
        Box::new(interpolating(control)?)
    } else {
        Box::new(bspline_clamped(control)?)
    })
}

/// How many samples one every `spacing_m` along `curve` takes, first and last included (at
/// least 2): a number to check against a budget before [`sample_by_arc_length`] allocates
/// them (infinite for a spacing of 0).
pub fn samples_for_spacing(curve: &dyn Curve, spacing_m: f64) -> f64 {
    ((arc_length(curve, 0.0, 1.0) / spacing_m).round() + 1.0).max(2.0)
}

/// `count ≥ 2` points equally spaced by arc length along `curve`, first and last included.
/// The arc length is tabulated on 2,000 parameter steps per sample (at least 20,000, at most
/// 4,000,000) and inverted by linear interpolation.
pub fn sample_by_arc_length(curve: &dyn Curve, count: usize) -> Vec<Point3> {
    arc_length_parameters(curve, count)
        .into_iter()
        .map(|u| curve.at(u))
        .collect()
}

/// The parameters of [`sample_by_arc_length`]'s samples.
pub fn arc_length_parameters(curve: &dyn Curve, count: usize) -> Vec<f64> {
    let count = count.max(2);
    // 2,000 chords per sample, at most 4,000,000 (32 MB of table, 40 chords per sample at
    // 100,000 samples): the table's size is bounded whatever is asked.
    let steps = count.saturating_mul(2000).clamp(20_000, 4_000_000);
    let u_at = |k: usize| k as f64 / steps as f64;
    let mut s_table = Vec::with_capacity(steps + 1);
    let mut previous = curve.at(0.0);
    let mut s = 0.0;
    for k in 0..=steps {
        let p = curve.at(u_at(k));
        s += dist3(&previous, &p);
        previous = p;
        s_table.push(s);
    }
    let total = s;
    let mut out = Vec::with_capacity(count);
    let mut k = 0;
    for j in 0..count {
        let target = total * j as f64 / (count - 1) as f64;
        while k + 1 < steps && s_table[k + 1] < target {
            k += 1;
        }
        let (s0, s1) = (s_table[k], s_table[k + 1]);
        let f = if s1 > s0 {
            (target - s0) / (s1 - s0)
        } else {
            0.0
        };
        out.push(u_at(k) + f * (u_at(k + 1) - u_at(k)));
    }
    out
}

/// The arc length of `curve` between parameters `u0` and `u1`, m (by 20,000 chords).
pub fn arc_length(curve: &dyn Curve, u0: f64, u1: f64) -> f64 {
    let steps = 20_000;
    let mut previous = curve.at(u0);
    let mut s = 0.0;
    for k in 1..=steps {
        let p = curve.at(u0 + (u1 - u0) * k as f64 / steps as f64);
        s += dist3(&previous, &p);
        previous = p;
    }
    s
}
