//! The constraints along a move's grid and the TOPP-RA-style passes that give its profile.

use urdraw_kin::JointVector;

use super::path::PathPoint;
use super::sampling::{Sampled, failure_at};
use super::{Move, MoveKind, Profile, TrajectoryError, WaypointMark};
use crate::controller::{ControlError, StepContext};
use crate::joint_move::MotionLimits;
use crate::options::PathOptions;
use crate::plan::Plan;
use crate::preflight::PreflightReason;

/// What the limits ask at one grid point: the pen's `|p'|` and curvature, and `q'`, `q''`
/// — on both sides at a boundary between pieces, where `q''` jumps with the curvature.
#[derive(Clone, Copy, Debug)]
pub(super) struct Constraint {
    /// `|p'|`.
    pub(super) c: f64,
    /// Curvature, 1/m.
    pub(super) kappa: f64,
    pub(super) dq: JointVector,
    /// `q''` before and after the grid point (equal inside a piece).
    pub(super) ddq: [JointVector; 2],
    /// The largest `x` the acceleration limits alone allow, at margin 1. Every acceleration
    /// constraint is homogeneous of degree one in `(s̈, ṡ²)`, so at margin `m` it is
    /// `m·accel_x`: one search serves every margin.
    pub(super) accel_x: f64,
}

impl Constraint {
    /// The distinct `q''` (one inside a piece, two at a boundary).
    pub(super) fn ddqs(&self) -> &[JointVector] {
        if self.ddq[0] == self.ddq[1] {
            &self.ddq[..1]
        } else {
            &self.ddq
        }
    }

    /// The `u = s̈` interval feasible at this grid point with `x = ṡ²`, or `None`.
    pub(super) fn interval(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        let mut lo = f64::NEG_INFINITY;
        let mut hi = f64::INFINITY;
        for ddq in self.ddqs() {
            for j in 0..6 {
                let (a, b) = (self.dq[j], ddq[j] * x);
                let amax = lim.joint_accel[j];
                if a.abs() < 1e-12 {
                    if b.abs() > amax {
                        return None;
                    }
                    continue;
                }
                let (l, h) = ((-amax - b) / a, (amax - b) / a);
                let (l, h) = if l <= h { (l, h) } else { (h, l) };
                lo = lo.max(l);
                hi = hi.min(h);
            }
        }
        if self.c > 0.0 {
            let centripetal = self.kappa * self.c * self.c * x;
            let room = lim.tcp_accel * lim.tcp_accel - centripetal * centripetal;
            if room < 0.0 {
                return None;
            }
            let tangential = room.sqrt() / self.c;
            lo = lo.max(-tangential);
            hi = hi.min(tangential);
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The largest fraction of a speed limit of `lim` the pen or a joint reaches at `ṡ`.
    pub(super) fn speed_fraction(&self, s_dot: f64, lim: &Scaled) -> f64 {
        let mut f = self.c * s_dot / lim.tcp_speed;
        for j in 0..6 {
            f = f.max(self.dq[j].abs() * s_dot / lim.joint_speed[j]);
        }
        f
    }

    /// The largest `x` the speed limits allow.
    pub(super) fn speed_bound(&self, lim: &Scaled) -> f64 {
        let mut x = f64::INFINITY;
        if self.c > 0.0 {
            x = x.min((lim.tcp_speed / self.c).powi(2));
        }
        for j in 0..6 {
            if self.dq[j].abs() > 1e-12 {
                x = x.min((lim.joint_speed[j] / self.dq[j]).powi(2));
            }
        }
        x
    }

    /// The maximum velocity curve: the largest `x` the speed limits allow and with a
    /// feasible `u`.
    pub(super) fn max_x(&self, lim: &Scaled) -> f64 {
        self.speed_bound(lim).min(lim.margin * self.accel_x)
    }

    /// The largest `x` with a feasible `u` under `lim`'s accelerations (at most 10⁶), in
    /// closed form. Each joint row `|a·u + b·x| ≤ A` bounds `u` between two lines in `x`,
    /// `l(x) ≤ u ≤ h(x)`; the pen's acceleration bounds `|u| ≤ w(x) = √(a² − (κc²x)²)/c`.
    /// Every such condition holds on an interval `[0, sᵢ]` (the feasible set is convex and
    /// holds `x = 0`), so the answer is the least `sᵢ`: of every pair `lᵢ ≤ hⱼ` (linear),
    /// every `lᵢ ≤ w` and `−w ≤ hⱼ` (quadratic), and `w` being defined.
    pub(super) fn accel_bound(&self, lim: &Scaled) -> f64 {
        let mut best: f64 = 1e6;
        // The lines l and h: (value at 0, slope).
        let mut lows: [(f64, f64); 12] = [(0.0, 0.0); 12];
        let mut highs: [(f64, f64); 12] = [(0.0, 0.0); 12];
        let mut n = 0;
        for ddq in self.ddqs() {
            for j in 0..6 {
                let (a, b, amax) = (self.dq[j], ddq[j], lim.joint_accel[j]);
                if a.abs() < 1e-12 {
                    if b.abs() > 1e-12 {
                        best = best.min(amax / b.abs());
                    }
                    continue;
                }
                // u = (±A − b·x)/a.
                // (−A)/a is −(A/a) exactly: one division for both.
                let p2 = amax / a;
                let (p1, r) = (-p2, -b / a);
                let (pl, ph) = if a > 0.0 { (p1, p2) } else { (p2, p1) };
                lows[n] = (pl, r);
                highs[n] = (ph, r);
                n += 1;
            }
        }
        let (lows, highs) = (&lows[..n], &highs[..n]);
        for &(pl, rl) in lows {
            for &(ph, rh) in highs {
                // (pl − ph) + (rl − rh)·x ≤ 0, with pl ≤ ph.
                if rl - rh > 0.0 {
                    best = best.min((ph - pl) / (rl - rh));
                }
            }
        }
        if self.c > 0.0 {
            let (c, amax) = (self.c, lim.tcp_accel);
            let k2 = (self.kappa * c) * (self.kappa * c);
            if self.kappa > 0.0 {
                best = best.min(amax / (self.kappa * c * c));
            }
            // m(x) = p + r·x ≤ w(x) for m = l and m = −h: m − w is convex and ≤ 0 at 0, so
            // where m ≤ 0 at the end of w's domain it holds all along; otherwise it ends
            // where m = w > 0, the quadratic's larger root.
            let x_w = if self.kappa > 0.0 {
                amax / (self.kappa * c * c)
            } else {
                f64::INFINITY
            };
            let mut under_w = |p: f64, r: f64| {
                if !x_w.is_finite() {
                    // No curvature: w = a/c, a linear condition (the quadratic would cancel
                    // catastrophically for a joint that hardly moves, |p| ~ 10⁹).
                    if r > 0.0 {
                        best = best.min(((amax / c - p) / r).max(0.0));
                    }
                    return;
                }
                let at_end = p + r * x_w;
                if at_end <= 0.0 {
                    return;
                }
                // (r² + κ²c²)x² + 2pr·x + p² − a²/c² ≤ 0: its larger root.
                let (qa, qb, qc) = (r * r + k2, 2.0 * p * r, p * p - amax * amax / (c * c));
                if qa <= 0.0 {
                    return;
                }
                let disc = qb * qb - 4.0 * qa * qc;
                let root = if disc > 0.0 {
                    (-qb + disc.sqrt()) / (2.0 * qa)
                } else {
                    0.0
                };
                best = best.min(root.max(0.0));
            };
            for &(p, r) in lows {
                under_w(p, r);
            }
            for &(p, r) in highs {
                under_w(-p, -r);
            }
        }
        best.max(0.0)
    }
}

/// The limits times a margin.
#[derive(Clone, Copy, Debug)]
pub(super) struct Scaled {
    pub(super) joint_speed: [f64; 6],
    pub(super) joint_accel: [f64; 6],
    pub(super) tcp_speed: f64,
    pub(super) tcp_accel: f64,
    /// The fraction of the limits.
    pub(super) margin: f64,
}

impl Scaled {
    pub(super) fn new(l: &MotionLimits, margin: f64) -> Self {
        Self {
            margin,
            joint_speed: l.joint_speed_rad_per_s.map(|v| v * margin),
            joint_accel: l.joint_accel_rad_per_s2.map(|v| v * margin),
            tcp_speed: l.tcp_speed_m_per_s * margin,
            tcp_accel: l.tcp_accel_m_per_s2 * margin,
        }
    }
}

/// The most joint rows a [`Step`] holds: six joints, at each end up to two `q''` (a boundary
/// between pieces).
const MAX_ROWS: usize = 24;

/// One interval of the grid, from point `k` to `k + 1`, `ds` long: the values `y = ṡ²` at
/// `k + 1` that a step from `x = ṡ²` at `k` can reach with the constant `u = (y − x)/(2·ds)`
/// feasible at *both* ends (TOPP-RA's first-order interpolation scheme).
///
/// Every joint row `|p·y + q·x| ≤ A` (an end's `q'·u + q''·ṡ²`, in `x` and `y`) is kept as the
/// two lines it bounds `y` between, `y = slope·x ± m·reach` (`slope = −q/p`, `reach = A/|p|`
/// at margin 1, `m` the margin: every acceleration limit of a [`Scaled`] is its margin times
/// the one at margin 1), so that each of the many evaluations the passes make is two
/// multiply-adds a row, in fixed arrays the compiler vectorises. A row with `p = 0` bounds `x`
/// alone, and all of them together are one cap on `x`.
#[derive(Clone, Debug)]
pub(super) struct Step {
    slope: [f64; MAX_ROWS],
    reach: [f64; MAX_ROWS],
    /// The rows in use.
    rows: usize,
    /// The largest `x` the rows with `p = 0` allow at margin 1.
    x_cap: f64,
    /// The pen's acceleration at the start of the step.
    pen_a: PenStart,
    /// The pen's acceleration at its end.
    pen_b: PenEnd,
}

/// The pen's acceleration at a step's start, `|u| ≤ w(x) = √(a² − (κc²x)²)/c` with
/// `u = (y − x)·k`: `y` within `x ± w/k`. Its constants, worked out once a step.
#[derive(Clone, Copy, Debug)]
struct PenStart {
    /// `|p'|` (0 where the pen does not move: no bound).
    c: f64,
    /// `κc²`.
    kc2: f64,
    /// `1/c`.
    inv_c: f64,
    /// `1/k = 2·ds`.
    inv_k: f64,
}

/// The pen's acceleration at a step's end, `c²(y − x)²k² + (κc²)²y² ≤ a²`: `y` between the
/// roots of `qa·y² + qb·y + qc`, `qb = −2x·c²k²`, `qc = x²c²k² − a²`. Its constants.
#[derive(Clone, Copy, Debug)]
struct PenEnd {
    /// `|p'|` (0 where the pen does not move: no bound).
    c: f64,
    /// `c²k²`.
    c2k2: f64,
    /// `qa = c²k² + (κc²)²`.
    qa: f64,
    /// `1/(2·qa)`.
    inv_2qa: f64,
}

/// How far below the root of its step the backward pass stops, a fraction of `ṡ²`. At the
/// root itself the `y` a step can reach pinches to one value, and in this first-order scheme
/// that value can be far below the next point's bound (`hi` falls with `x` there): the
/// forward pass, which runs into the backward curve, would all but stop the pen there. A part
/// in 10⁴ below (5·10⁻⁵ of the speed) opens the interval again: on the dots picture's 4,233
/// moves the time-optimal total was 3,153.04 s at the root, 3,152.57 s a part in 10⁴ below it
/// (3,152.43 s with the regula falsi's part in 10³ before, 3,153.48 s a part in 10³ below).
const BACKWARD_BELOW_ROOT: f64 = 1e-4;

/// A value of a bound and its derivative in `x`.
type Sloped = (f64, f64);

impl Step {
    /// The step from `a` to `b`, `ds` apart; `unit` the limits at margin 1.
    #[cfg(test)]
    pub(super) fn new(a: &Constraint, b: &Constraint, ds: f64, unit: &Scaled) -> Self {
        let mut step = Self::none();
        step.set(a, b, ds, unit);
        step
    }

    /// A step that bounds nothing, to be [`Step::set`].
    pub(super) fn none() -> Self {
        Self {
            slope: [0.0; MAX_ROWS],
            reach: [f64::INFINITY; MAX_ROWS],
            rows: 0,
            x_cap: f64::INFINITY,
            pen_a: PenStart {
                c: 0.0,
                kc2: 0.0,
                inv_c: f64::INFINITY,
                inv_k: 0.0,
            },
            pen_b: PenEnd {
                c: 0.0,
                c2k2: 0.0,
                qa: 0.0,
                inv_2qa: f64::INFINITY,
            },
        }
    }

    /// Makes this the step from `a` to `b`, `ds` apart; `unit` the limits at margin 1
    /// (written in place: a step is 424 bytes, and one built elsewhere was copied in).
    pub(super) fn set(&mut self, a: &Constraint, b: &Constraint, ds: f64, unit: &Scaled) {
        let k = 1.0 / (2.0 * ds);
        let c2k2 = b.c * b.c * k * k;
        let kc2_b = b.kappa * b.c * b.c;
        let qa = c2k2 + kc2_b * kc2_b;
        // The rows past `rows` are no bound (slope 0, reach ∞; `sloped_bounds` reads them
        // four at a time).
        self.slope = [0.0; MAX_ROWS];
        self.reach = [f64::INFINITY; MAX_ROWS];
        self.rows = 0;
        self.x_cap = f64::INFINITY;
        self.pen_a = PenStart {
            c: a.c,
            kc2: a.kappa * a.c * a.c,
            inv_c: 1.0 / a.c,
            inv_k: 2.0 * ds,
        };
        self.pen_b = PenEnd {
            c: b.c,
            c2k2,
            qa,
            inv_2qa: 1.0 / (2.0 * qa),
        };
        let mut row = |p: f64, q: f64, j: usize| {
            let amax = unit.joint_accel[j];
            if p.abs() < 1e-12 {
                if q != 0.0 {
                    self.x_cap = self.x_cap.min(amax / q.abs());
                }
            } else if self.rows < MAX_ROWS {
                self.slope[self.rows] = -q / p;
                self.reach[self.rows] = amax / p.abs();
                self.rows += 1;
            }
        };
        for j in 0..6 {
            // q'_k·u + q''_k·x, with u = (y − x)·k.
            for ddq in a.ddqs() {
                row(a.dq[j] * k, ddq[j] - a.dq[j] * k, j);
            }
            // q'_{k+1}·u + q''_{k+1}·y.
            for ddq in b.ddqs() {
                row(b.dq[j] * k + ddq[j], -b.dq[j] * k, j);
            }
        }
    }

    /// The feasible `y` from `x`, or `None`.
    pub(super) fn interval(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        self.bounds(x, lim).filter(|(lo, hi)| lo <= hi)
    }

    /// [`Step::interval`]'s bounds before they are checked to overlap (`lo > hi` where the
    /// step is infeasible); `None` where a single constraint allows no `y` at all.
    pub(super) fn bounds(&self, x: f64, lim: &Scaled) -> Option<(f64, f64)> {
        self.sloped_bounds(x, lim, false)
            .map(|((lo, _), (hi, _))| (lo, hi))
    }

    /// [`Step::bounds`] with the derivatives in `x` of the bounds that are active (where
    /// `slopes`; zeros otherwise): one of the subgradients of `lo`, which is convex, and of
    /// `hi`, which is concave.
    fn sloped_bounds(&self, x: f64, lim: &Scaled, slopes: bool) -> Option<(Sloped, Sloped)> {
        let m = lim.margin;
        if x > m * self.x_cap {
            return None;
        }
        let (slope, reach) = (&self.slope[..self.rows], &self.reach[..self.rows]);
        // Four rows at a time, each into its own running bound (no chain of dependent
        // comparisons; the largest and smallest are the same whatever the order). The rows
        // past `rows` are no bound (slope 0, reach ∞: −∞ and +∞), so the groups may run over.
        let mut lo4 = [0.0_f64; 4];
        let mut hi4 = [f64::INFINITY; 4];
        let groups = self.rows.div_ceil(4);
        for (s4, r4) in self
            .slope
            .chunks_exact(4)
            .zip(self.reach.chunks_exact(4))
            .take(groups)
        {
            for i in 0..4 {
                let mid = s4[i] * x;
                let (l, h) = (mid - m * r4[i], mid + m * r4[i]);
                // Plain comparisons, not f64::max/min (whose NaN rules cost a blend a row):
                // no value here is NaN (a row past `rows` at an infinite x is, and is then
                // no bound either).
                lo4[i] = if l > lo4[i] { l } else { lo4[i] };
                hi4[i] = if h < hi4[i] { h } else { hi4[i] };
            }
        }
        let larger = |a: f64, b: f64| if b > a { b } else { a };
        let smaller = |a: f64, b: f64| if b < a { b } else { a };
        let lo = larger(larger(lo4[0], lo4[1]), larger(lo4[2], lo4[3]));
        let hi = smaller(smaller(hi4[0], hi4[1]), smaller(hi4[2], hi4[3]));
        let (mut dlo, mut dhi) = (0.0, 0.0);
        if slopes {
            // The row that gave each bound (the first, where several give it).
            if let Some(i) = (0..self.rows).find(|&i| slope[i] * x - m * reach[i] == lo) {
                dlo = slope[i];
            }
            if let Some(i) = (0..self.rows).find(|&i| slope[i] * x + m * reach[i] == hi) {
                dhi = slope[i];
            }
        }
        let mut lo = (lo, dlo);
        let mut hi = (hi, dhi);
        let amax = lim.tcp_accel;
        let pen = &self.pen_a;
        if pen.c > 0.0 {
            let kx = pen.kc2 * x;
            let room = amax * amax - kx * kx;
            if room < 0.0 {
                return None;
            }
            let root = room.sqrt();
            let w_k = root * pen.inv_c * pen.inv_k;
            // dw/dx = −(κc²)²x/(c·√room).
            let dw_k = if !slopes {
                0.0
            } else if root > 0.0 {
                -pen.kc2 * kx * pen.inv_c * pen.inv_k / root
            } else {
                f64::NEG_INFINITY
            };
            lo = max_sloped(lo, (x - w_k, 1.0 - dw_k));
            hi = min_sloped(hi, (x + w_k, 1.0 + dw_k));
        }
        let pen = &self.pen_b;
        if pen.c > 0.0 {
            let qb = -2.0 * x * pen.c2k2;
            let qc = x * x * pen.c2k2 - amax * amax;
            let disc = qb * qb - 4.0 * pen.qa * qc;
            if disc < 0.0 {
                return None;
            }
            let root = disc.sqrt();
            // d(disc)/dx = 2·qb·qb' − 4·qa·qc', qb' = −2c²k², qc' = 2x·c²k².
            let droot = if !slopes {
                0.0
            } else if root > 0.0 {
                (2.0 * qb * (-2.0 * pen.c2k2) - 4.0 * pen.qa * (2.0 * x * pen.c2k2)) / (2.0 * root)
            } else {
                f64::NEG_INFINITY
            };
            let d = 2.0 * pen.c2k2;
            lo = max_sloped(lo, ((-qb - root) * pen.inv_2qa, (d - droot) * pen.inv_2qa));
            hi = min_sloped(hi, ((-qb + root) * pen.inv_2qa, (d + droot) * pen.inv_2qa));
        }
        Some((lo, hi))
    }

    /// The backward pass's step: the most `x` in `[0, x0]` (`x0` the maximum velocity curve)
    /// from which some `y ≤ limit` is reachable, less [`BACKWARD_BELOW_ROOT`] where braking
    /// binds.
    ///
    /// `g(x) = lo(x) − min(hi(x), limit)` is feasible where `g ≤ 0`; `lo` is convex in `x` and
    /// `hi` concave (the constraints are slabs and ellipses in `(x, y)`), so `g` is convex and
    /// its root is found by Newton's method from above: every tangent of a convex function
    /// lies below it, so each step stays at or above the root, and on the slabs'
    /// piecewise-linear part lands on it exactly. Every answer is a feasible value: a Newton
    /// step that lands feasible is the root, and bisection (where `g` is undefined or its
    /// tangent useless) only ever keeps feasible points as its lower end.
    pub(super) fn backward(&self, x0: f64, limit: f64, lim: &Scaled) -> f64 {
        let start = x0.min(lim.margin * self.x_cap);
        let root = self.backward_root(start, limit, lim);
        if root < start {
            root * (1.0 - BACKWARD_BELOW_ROOT)
        } else {
            root
        }
    }

    /// The root of `g` at or below `start` (feasible), or `start` when it is feasible:
    /// Newton's method from above, safeguarded by bisection (as Numerical Recipes' `rtsafe`)
    /// where `g` is undefined (beyond an ellipse's end), its tangent is flat or vertical, or
    /// a step would not halve the one before it. A Newton step that lands on a feasible point
    /// has found the root (by convexity it cannot pass it); a bisection that does only moves
    /// the feasible end of the bracket.
    fn backward_root(&self, start: f64, limit: f64, lim: &Scaled) -> f64 {
        let g = |x: f64| -> Sloped {
            match self.sloped_bounds(x, lim, true) {
                Some((lo, hi)) => {
                    let hi = min_sloped(hi, (limit, 0.0));
                    (lo.0 - hi.0, lo.1 - hi.1)
                }
                None => (f64::INFINITY, f64::NAN),
            }
        };
        let (mut b, (mut gb, mut db)) = (start, g(start));
        if gb <= 0.0 {
            return b;
        }
        // `a` feasible (rest always is), `b` not.
        let mut a = 0.0;
        let mut last_step = f64::INFINITY;
        for _ in 0..200 {
            if b - a <= 1e-9 * b {
                break;
            }
            let newton_step = gb / db;
            let newton = gb.is_finite()
                && db.is_finite()
                && db > 0.0
                && newton_step < b - a
                && newton_step <= 0.5 * last_step;
            let next = if newton {
                b - newton_step
            } else {
                0.5 * (a + b)
            };
            let (gn, dn) = g(next);
            if gn <= 0.0 {
                if newton {
                    return next;
                }
                last_step = next - a;
                a = next;
                continue;
            }
            last_step = b - next;
            // Newton converged from above, a rounding error off the root: just below it.
            if newton && b - next <= 1e-12 * b {
                let below = next * (1.0 - 1e-9);
                if g(below).0 <= 0.0 {
                    return below;
                }
            }
            (b, gb, db) = (next, gn, dn);
        }
        a
    }
}

/// The larger of two bounds, with its derivative.
fn max_sloped(a: Sloped, b: Sloped) -> Sloped {
    if b.0 > a.0 { b } else { a }
}

/// The smaller of two bounds, with its derivative.
fn min_sloped(a: Sloped, b: Sloped) -> Sloped {
    if b.0 < a.0 { b } else { a }
}

/// The fastest `ṡ` profile on a grid, rest to rest, and the times at the grid points:
/// the maximum velocity curve, then a backward pass (from rest at the end, the most `ṡ²` from
/// which each step can still reach what follows) and a forward pass (from rest at the start,
/// the most `ṡ²` each step can reach), every step feasible at both of its ends.
pub(super) fn integrate(
    s: &[f64],
    cons: &[Constraint],
    steps: &[Step],
    stops: &[bool],
    lim: &Scaled,
    scratch: &mut Passes,
) -> (Vec<f64>, Vec<f64>) {
    let n = s.len();
    let Passes { mvc, back, fwd } = scratch;
    mvc.clear();
    mvc.extend(
        cons.iter()
            .zip(stops)
            .map(|(c, stop)| if *stop { 0.0 } else { c.max_x(lim) }),
    );
    // Rest at both ends: back[0] and back[n − 1] stay 0.
    back.clear();
    back.resize(n, 0.0);
    for k in (1..n - 1).rev() {
        back[k] = steps[k].backward(mvc[k], back[k + 1], lim);
    }
    fwd.clear();
    fwd.resize(n, 0.0);
    for k in 0..n - 1 {
        let ds = s[k + 1] - s[k];
        fwd[k + 1] = match steps[k].interval(fwd[k], lim) {
            Some((lo, hi)) if lo <= back[k + 1] => hi.min(back[k + 1]).max(0.0),
            // Not expected (the backward pass made every x up to `back` feasible): brake as
            // hard as the start of the step allows.
            _ => {
                let brake = cons[k].interval(fwd[k], lim).map_or(0.0, |(lo, _)| lo);
                (fwd[k] + 2.0 * ds * brake).clamp(0.0, back[k + 1])
            }
        };
    }
    let v: Vec<f64> = fwd.iter().map(|x| x.max(0.0).sqrt()).collect();
    let mut t = vec![0.0; n];
    for k in 0..n - 1 {
        let ds = s[k + 1] - s[k];
        let sum = v[k] + v[k + 1];
        // An interval between two stops (every other interval can speed up from rest) takes
        // the time of a rest-to-rest move at a tenth of the pen's acceleration, never no
        // time; `Profile::at` samples it so.
        t[k + 1] = t[k]
            + if sum > 0.0 {
                2.0 * ds / sum
            } else {
                2.0 * (ds / (0.1 * lim.tcp_accel)).sqrt()
            };
    }
    (v, t)
}

/// The passes' curves, kept from move to move (their memory reused).
#[derive(Default)]
pub(super) struct Passes {
    mvc: Vec<f64>,
    back: Vec<f64>,
    fwd: Vec<f64>,
}

/// What [`profile_move`] works in, kept by each thread from move to move: a move's
/// constraints, steps and passes need no allocation of their own once the largest move so
/// far has been profiled (no more than the plan's grid, which is checked before planning).
#[derive(Default)]
pub(super) struct Scratch {
    cons: Vec<Constraint>,
    befores: Vec<Option<PathPoint>>,
    derivatives: Vec<Option<(JointVector, [JointVector; 2])>>,
    steps: Vec<Step>,
    stops: Vec<bool>,
    passes: Passes,
}

/// One move's constraints along its grid and its time parametrisation: the planned profile
/// (at the margin, steady on a stroke when that costs little), the time-optimal bound, the
/// times its waypoints are passed.
pub(super) fn profile_move(
    ctx: &StepContext<'_>,
    plan: &Plan,
    sampled: Sampled,
    planned: &Scaled,
    full: &Scaled,
    options: &PathOptions,
    scratch: &mut Scratch,
) -> Result<Move, TrajectoryError> {
    let Sampled {
        kind,
        waypoint_of,
        path,
        marks,
        reversals,
        s_grid,
        tags,
        points,
        qs,
        q_end,
        ..
    } = sampled;
    let n = s_grid.len();
    let fail = |s: f64, reason: PreflightReason| failure_at(plan, &marks, &waypoint_of, s, reason);
    // The path's own p' and curvature (the larger of the two pieces' at a boundary), and
    // q'(s) = J_b⁻¹·V_b and q''(s) = J_b⁻¹·(dV_b/ds − J̇_b·q'), V_b the pen's body twist per
    // unit of path — exact at every grid point, and on both sides of a boundary between
    // pieces, where the path's second derivative (and with it q'') jumps.
    let Scratch {
        cons,
        befores,
        derivatives,
        steps,
        stops,
        passes,
    } = scratch;
    cons.clear();
    befores.clear();
    befores.extend(
        tags.iter()
            .map(|tag| tag.ends.map(|i| path.pieces[i].at(path.pieces[i].length))),
    );
    for k in 0..n {
        let here = &points[k];
        let before = befores[k];
        if k % DERIVATIVES_BLOCK == 0 {
            let end = n.min(k + DERIVATIVES_BLOCK);
            joint_derivatives(
                ctx,
                &qs[k..end],
                &points[k..end],
                &befores[k..end],
                derivatives,
            );
        }
        let derivatives = derivatives[k % DERIVATIVES_BLOCK]
            .ok_or_else(|| fail(s_grid[k], ControlError::NotInvertible.into()))?;
        let mut constraint = Constraint {
            c: here.tangent.norm(),
            kappa: before.map_or(here.curvature, |b| here.curvature.max(b.curvature)),
            dq: derivatives.0,
            ddq: derivatives.1,
            accel_x: 0.0,
        };
        constraint.accel_x = constraint.accel_bound(full);
        cons.push(constraint);
    }
    let intervals = n.saturating_sub(1);
    if steps.len() < intervals {
        steps.resize(intervals, Step::none());
    }
    for (k, step) in steps[..intervals].iter_mut().enumerate() {
        step.set(&cons[k], &cons[k + 1], s_grid[k + 1] - s_grid[k], full);
    }
    let (cons, steps) = (&cons[..], &steps[..intervals]);
    // The pen comes to rest where the path turns back on itself.
    stops.clear();
    stops.resize(n, false);
    for &vertex in &reversals {
        let s = marks[vertex];
        if let Some(k) = s_grid.iter().position(|g| (g - s).abs() < 1e-9) {
            stops[k] = true;
        }
    }
    let stops = &stops[..];
    // The time-optimal profile under the full limits; the planned one is it slowed down in
    // time by λ (speeds over λ, accelerations over λ²): λ = 1/√m brings every acceleration
    // within the margin m, and λ = r/m every speed, r being the largest fraction of a speed
    // limit the optimal profile reaches. Where no speed limit binds this is exactly the
    // optimum at margin m (every acceleration constraint is homogeneous in (s̈, ṡ²)); where
    // one does, a little slower than it.
    let (mut v, mut t) = if n >= 2 {
        integrate(&s_grid, cons, steps, stops, full, passes)
    } else {
        (vec![0.0; n], vec![0.0; n])
    };
    let time_optimal_secs = t.last().copied().unwrap_or(0.0);
    let speed_fraction = (0..n)
        .map(|k| cons[k].speed_fraction(v[k], full))
        .fold(0.0, f64::max);
    let slow_down = (1.0 / planned.margin.sqrt()).max(speed_fraction / planned.margin);
    // The accelerations alone would allow the optimal profile at √m of its speed: what a
    // steady stroke may cruise at (its own pass then holds the speed limits).
    let accel_scaled: Vec<f64> = v.iter().map(|v| v * planned.margin.sqrt()).collect();
    v.iter_mut().for_each(|v| *v /= slow_down);
    t.iter_mut().for_each(|t| *t *= slow_down);
    // A steady stroke: the pen speed capped at the slowest the fastest profile goes in
    // the middle of the stroke, so that it speeds up before and slows after it only.
    if kind == MoveKind::Stroke && options.steady_fraction > 0.0 && n >= 2 {
        let f = options.steady_fraction.min(1.0);
        let (lo, hi) = (path.length * (1.0 - f) / 2.0, path.length * (1.0 + f) / 2.0);
        let cruise = (0..n)
            .filter(|&k| (lo..=hi).contains(&s_grid[k]))
            .map(|k| accel_scaled[k] * cons[k].c)
            .fold(f64::INFINITY, f64::min);
        // The cruise alone, over the middle, would take longer than the cost allows:
        // no need to try.
        let allowed_secs = options.steady_cost * time_optimal_secs;
        let too_slow = f * path.length / cruise > allowed_secs;
        if cruise.is_finite() && cruise > 0.0 && !too_slow {
            let steady = Scaled {
                tcp_speed: planned.tcp_speed.min(cruise),
                ..*planned
            };
            // Nor when no profile under the steady limits could be fast enough (most of a
            // dots picture's strokes, whose cruise clips them everywhere).
            let at_least = steady_secs_at_least(&s_grid, cons, &accel_scaled, &steady);
            if at_least <= allowed_secs * (1.0 + 1e-9) {
                let (v2, t2) = integrate(&s_grid, cons, steps, stops, &steady, passes);
                if t2[n - 1] <= allowed_secs {
                    (v, t) = (v2, t2);
                }
            }
        }
    }
    // Stretched in time to a whole number of ticks (speeds scale by 1/f, accelerations
    // by 1/f², f ≥ 1): every tick of the move is a whole control period, the last one
    // ends at rest at its end.
    let duration = t.last().copied().unwrap_or(0.0);
    if duration > 0.0 {
        let ticks = ((duration / options.tick_secs) * (1.0 - 1e-12))
            .ceil()
            .max(1.0);
        let f = ticks * options.tick_secs / duration;
        t.iter_mut().for_each(|t| *t *= f);
        v.iter_mut().for_each(|v| *v /= f);
        if let Some(last) = t.last_mut() {
            *last = ticks * options.tick_secs;
        }
    }
    let profile = Profile { s: s_grid, v, t };
    let mut waypoints = Vec::new();
    let mut interval = 0;
    for (vertex, w) in waypoint_of.iter().enumerate() {
        if let Some(index) = w {
            let s = marks[vertex];
            // The time the profile passes s.
            let t_secs = time_at(&profile, s, &mut interval);
            waypoints.push(WaypointMark {
                index: *index,
                s,
                t_secs,
            });
        }
    }
    Ok(Move {
        kind,
        path,
        profile,
        waypoints,
        time_optimal_secs,
        q_end,
    })
}

/// A lower bound on the duration of the profile `integrate` finds under `steady` (the planned
/// limits with the pen's speed capped), from the time-optimal profile at the full limits
/// slowed to the margin's accelerations (`accel_scaled`, `√m·ṡ`): a profile feasible at
/// margin `m` is, sped up by `1/√m`, feasible at the full limits (every acceleration
/// constraint is homogeneous in `(s̈, ṡ²)`, and its speeds stay within `√m` of theirs), so
/// it is nowhere faster than `accel_scaled`, nor than the cap allows the pen. (A part in 10³
/// of speed covers the backward pass's stop below each root, a part in 10⁴ of `ṡ²`.)
fn steady_secs_at_least(
    s: &[f64],
    cons: &[Constraint],
    accel_scaled: &[f64],
    steady: &Scaled,
) -> f64 {
    let fastest = |k: usize| {
        let v = accel_scaled[k] * (1.0 + 1e-3);
        if cons[k].c > 0.0 {
            v.min(steady.tcp_speed / cons[k].c)
        } else {
            v
        }
    };
    (0..s.len().saturating_sub(1))
        .map(|k| {
            let ds = s[k + 1] - s[k];
            // `integrate`'s time for an interval between two stops bounds the interval
            // however fast its ends.
            let between_stops = 2.0 * (ds / (0.1 * steady.tcp_accel)).sqrt();
            let sum = fastest(k) + fastest(k + 1);
            if sum > 0.0 {
                (2.0 * ds / sum).min(between_stops)
            } else {
                between_stops
            }
        })
        .sum()
}

/// Grid points whose joint derivatives are worked out together (the FK + `J_b` of a block
/// in SIMD batches, `urdraw_kin::jacobian_batch`, bit for bit the single calls' results;
/// `J̇_b·q'` in closed form, `BodyJacobian::dot_times`).
const DERIVATIVES_BLOCK: usize = 64;

/// `q'` and `q''` (on the side of `before` and of `here`) at joints `q`, the pen at `here` on
/// the path (and, at a boundary between pieces, `before`: the same point as the end of the
/// previous piece; inside a piece the two `q''` are one): for each of a block of grid points,
/// `None` where `J_b` is not invertible, into `out` (cleared first).
pub(super) fn joint_derivatives(
    ctx: &StepContext<'_>,
    qs: &[JointVector],
    heres: &[PathPoint],
    befores: &[Option<PathPoint>],
    out: &mut Vec<Option<(JointVector, [JointVector; 2])>>,
) {
    use urdraw_kin::jacobian_lu_batch;
    out.clear();
    out.extend(
        jacobian_lu_batch(ctx.model, ctx.tool0_from_tcp, qs)
            .iter()
            .zip(heres.iter().zip(befores))
            .map(|((pose, jb, lu), (here, before))| {
                // q' from J_b (factorised in the batch's lanes); then J̇_b·q' in closed form
                // from J_b's columns.
                let rt = pose.rotation_matrix().transpose();
                let (v, w) = (rt * here.tangent, rt * here.angular);
                let dq = lu.solve(&nalgebra::Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z))?;
                let jdot_dq = jb.dot_times(&dq);
                let ddq = |p: &PathPoint| -> Option<JointVector> {
                    // d/ds (Rᵀp') = Rᵀ(p'' − ω'×p'); d/ds (Rᵀω') = 0 (ω' is constant on a piece).
                    let a = rt * (p.bend - p.angular.cross(&p.tangent));
                    let rhs = nalgebra::Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0) - jdot_dq;
                    lu.solve(&rhs)
                };
                let after = ddq(here)?;
                let before = match before {
                    Some(p) => ddq(p)?,
                    None => after,
                };
                Some((dq, [before, after]))
            }),
    );
}

/// The time at which `profile` reaches parameter `s`.
pub(super) fn time_at(profile: &Profile, s: f64, interval: &mut usize) -> f64 {
    let n = profile.s.len();
    if n < 2 {
        return 0.0;
    }
    while *interval + 2 < n && profile.s[*interval + 1] < s {
        *interval += 1;
    }
    let i = *interval;
    let (s0, s1) = (profile.s[i], profile.s[i + 1]);
    let ds = s1 - s0;
    if ds <= 0.0 || s <= s0 {
        return profile.t[i];
    }
    if s >= s1 {
        return profile.t[i + 1];
    }
    let (v0, v1) = (profile.v[i], profile.v[i + 1]);
    let a = (v1 * v1 - v0 * v0) / (2.0 * ds);
    let d = s - s0;
    let tau = if a.abs() < 1e-12 {
        if v0 > 0.0 { d / v0 } else { 0.0 }
    } else {
        ((v0 * v0 + 2.0 * a * d).max(0.0).sqrt() - v0) / a
    };
    profile.t[i] + tau
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng, rngs::SmallRng};
    use urdraw_kin::JointVector;

    use super::{Constraint, Scaled, Step};
    use crate::joint_move::MotionLimits;

    fn random_constraint(rng: &mut SmallRng, boundary: bool) -> Constraint {
        let mut joints = |scale: f64| {
            JointVector::from_fn(|_, _| {
                // Now and then a joint that hardly moves (a row bounding x alone).
                if rng.random_bool(0.05) {
                    rng.random_range(-1e-13..1e-13)
                } else {
                    rng.random_range(-scale..scale)
                }
            })
        };
        let dq = joints(3.0);
        let ddq = joints(300.0);
        let other = if boundary { joints(300.0) } else { ddq };
        Constraint {
            c: if rng.random_bool(0.1) {
                0.0
            } else {
                rng.random_range(0.01..1.5)
            },
            kappa: if rng.random_bool(0.5) {
                0.0
            } else {
                rng.random_range(0.0..500.0)
            },
            dq,
            ddq: [other, ddq],
            accel_x: 0.0,
        }
    }

    /// The backward step's answer is feasible and within its stated distance of the largest
    /// feasible `x`, found here by bisection of the same feasibility (convex, feasible at 0).
    #[test]
    fn the_backward_step_is_feasible_and_just_below_the_largest_feasible_speed() {
        let mut rng = SmallRng::seed_from_u64(24);
        let unit = Scaled::new(&MotionLimits::default(), 1.0);
        let mut braking = 0;
        for case in 0..4096 {
            let a = random_constraint(&mut rng, case % 3 == 0);
            let b = random_constraint(&mut rng, case % 5 == 0);
            let ds = rng.random_range(1e-4..5e-3);
            let step = Step::new(&a, &b, ds, &unit);
            let lim = Scaled::new(&MotionLimits::default(), [1.0, 0.95][case % 2]);
            let (x0, limit) = (rng.random_range(0.0..2.0), rng.random_range(0.0..1.0));
            let g = |x: f64| match step.bounds(x, &lim) {
                Some((lo, hi)) => lo - hi.min(limit),
                None => f64::INFINITY,
            };
            assert!(g(0.0) <= 0.0, "case {case}: rest is infeasible");
            let root = if g(x0) <= 0.0 {
                x0
            } else {
                let (mut good, mut bad) = (0.0, x0);
                for _ in 0..200 {
                    let mid = 0.5 * (good + bad);
                    if g(mid) <= 0.0 { good = mid } else { bad = mid }
                }
                braking += 1;
                good
            };
            let got = step.backward(x0, limit, &lim);
            assert!(
                g(got) <= 0.0,
                "case {case}: {got} is infeasible (root {root})"
            );
            assert!(got <= x0, "case {case}: {got} above the start {x0}");
            assert!(
                got >= root * (1.0 - super::BACKWARD_BELOW_ROOT) * (1.0 - 1e-6) - 1e-15,
                "case {case}: {got} for the root {root}"
            );
        }
        // Most cases brake (the start infeasible), so the search itself is what is tested.
        assert!(braking > 2048, "only {braking} of 4,096 cases braked");
    }
}
