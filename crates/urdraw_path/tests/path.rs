use rand::{Rng, SeedableRng, rngs::SmallRng};
use urdraw_path::drawing::{Drawing, rdp};
use urdraw_path::spline::{self, Curve};
use urdraw_path::trace::{EdgeMap, trace};

#[test]
fn through_spline_passes_through_every_control_point() {
    let mut rng = SmallRng::seed_from_u64(3);
    for _ in 0..50 {
        let n = rng.random_range(4..12);
        let points: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                [
                    i as f64 * 0.02 + rng.random_range(0.0..0.01),
                    rng.random_range(-0.05..0.05),
                    0.05,
                ]
            })
            .collect();
        let s = spline::interpolating(&points).unwrap();
        // Knot parameters are the cumulative chord lengths: evaluate there.
        let mut t = vec![0.0];
        for w in points.windows(2) {
            let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
            t.push(t.last().unwrap() + d);
        }
        let total = *t.last().unwrap();
        for (p, ti) in points.iter().zip(&t) {
            let q = s.at(ti / total);
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(d <= 1e-6, "misses control point by {d}");
        }
    }
}

#[test]
fn bspline_ends_at_first_and_last_points_and_samples_are_equally_spaced() {
    let points = [
        [0.0, 0.0, 0.05],
        [0.03, 0.04, 0.05],
        [0.06, -0.02, 0.05],
        [0.1, 0.03, 0.05],
        [0.12, 0.0, 0.05],
    ];
    let b = spline::bspline_clamped(&points).unwrap();
    assert_eq!(b.at(0.0), points[0]);
    let end = b.at(1.0);
    assert!(
        (0..3).all(|c| (end[c] - points[4][c]).abs() < 1e-15),
        "{end:?}"
    );
    for curve in [&b as &dyn Curve, &spline::interpolating(&points).unwrap()] {
        let samples = spline::sample_by_arc_length(curve, 100);
        assert_eq!(samples.len(), 100);
        // Arc length between consecutive samples, integrated independently.
        let u = spline::arc_length_parameters(curve, 100);
        let arcs: Vec<f64> = u
            .windows(2)
            .map(|w| spline::arc_length(curve, w[0], w[1]))
            .collect();
        let mean = arcs.iter().sum::<f64>() / arcs.len() as f64;
        for a in &arcs {
            assert!((a - mean).abs() <= 0.01 * mean, "arc {a} vs mean {mean}");
        }
    }
    assert!(spline::bspline_clamped(&points[..3]).is_err());
    let mut bad = points;
    bad[2][1] = f64::NAN;
    assert!(spline::interpolating(&bad).is_err());
}

#[test]
fn rdp_keeps_corners_and_drops_collinear_points() {
    let line: Vec<[f64; 2]> = (0..=10).map(|i| [i as f64, 0.0]).collect();
    assert_eq!(rdp(&line, 0.1), vec![[0.0, 0.0], [10.0, 0.0]]);
    let corner = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 2.0]];
    assert_eq!(rdp(&corner, 0.1), vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]);
    // A stroke that doubles back keeps its turning point.
    let back = vec![[0.0, 0.0], [10.0, 0.0], [2.0, 0.0]];
    assert_eq!(rdp(&back, 1.0), back);
}

#[test]
fn merge_joins_touching_ends_and_order_shortens_travel() {
    let d = Drawing::new(vec![
        vec![[0.0, 0.0], [1.0, 0.0]],
        vec![[2.0, 0.0], [1.0, 0.05]],
        vec![[5.0, 5.0], [6.0, 5.0]],
    ]);
    let merged = d.merged(0.1);
    assert_eq!(merged.strokes.len(), 2);
    assert!(merged.strokes.iter().any(|s| s.len() == 4));
    // Ordering: random segments, greedy + 2-opt must beat the given order by far and never
    // lose a stroke or change what is drawn.
    let mut rng = SmallRng::seed_from_u64(9);
    let segments: Vec<Vec<[f64; 2]>> = (0..300)
        .map(|_| {
            let (x, y) = (rng.random_range(0.0..100.0), rng.random_range(0.0..100.0));
            vec![
                [x, y],
                [
                    x + rng.random_range(-2.0..2.0),
                    y + rng.random_range(-2.0..2.0),
                ],
            ]
        })
        .collect();
    let d = Drawing::new(segments);
    let ordered = d.ordered([0.0, 0.0], 20);
    let before = d.stats(Some([0.0, 0.0]));
    let after = ordered.stats(Some([0.0, 0.0]));
    assert_eq!(after.strokes, before.strokes);
    assert!((after.pen_down_length - before.pen_down_length).abs() < 1e-9);
    assert!(
        after.pen_up_length < before.pen_up_length / 5.0,
        "{} vs {}",
        after.pen_up_length,
        before.pen_up_length
    );
    let greedy_only = d.ordered([0.0, 0.0], 0).stats(Some([0.0, 0.0]));
    assert!(after.pen_up_length <= greedy_only.pen_up_length + 1e-9);
}

/// The greedy order (`ordered(origin, 0)`), found in a grid of the strokes' ends, is the
/// nearest-neighbour order by brute force — ties to the lower stroke, then its first end — over
/// random drawings: spread out, in tight clusters, on a line, with repeated points, and from
/// an origin inside or far outside them.
#[test]
fn the_greedy_order_is_the_brute_force_nearest_neighbour_order() {
    let mut rng = SmallRng::seed_from_u64(31);
    for case in 0..60 {
        let n = rng.random_range(1..400);
        let spread = [100.0, 1.0, 1e-3][case % 3];
        let centres: Vec<[f64; 2]> = (0..1 + case % 5)
            .map(|_| [rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)])
            .collect();
        let strokes: Vec<Vec<[f64; 2]>> = (0..n)
            .map(|k| {
                let c = centres[k % centres.len()];
                let on_line = case % 7 == 0;
                let mut point = || {
                    let x = c[0] + rng.random_range(-spread..spread);
                    let y = if on_line {
                        c[1]
                    } else {
                        c[1] + rng.random_range(-spread..spread)
                    };
                    // Now and then a point on a coarse lattice: exact ties.
                    if case % 4 == 1 {
                        [x.round(), y.round()]
                    } else {
                        [x, y]
                    }
                };
                let a = point();
                let b = if k % 5 == 0 { a } else { point() };
                vec![a, b]
            })
            .collect();
        let origin = if case % 2 == 0 {
            [0.0, 0.0]
        } else {
            [-1e4, 3e3]
        };
        let got = Drawing::new(strokes.clone()).ordered(origin, 0);
        // Brute force.
        let dist =
            |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let mut used = vec![false; n];
        let mut at = origin;
        let mut want: Vec<Vec<[f64; 2]>> = Vec::new();
        for _ in 0..n {
            let mut best = (f64::INFINITY, 0, false);
            for (i, s) in strokes.iter().enumerate() {
                if used[i] {
                    continue;
                }
                for (last, end) in [(false, s[0]), (true, s[1])] {
                    if dist(at, end) < best.0 {
                        best = (dist(at, end), i, last);
                    }
                }
            }
            let (_, i, last) = best;
            used[i] = true;
            let mut s = strokes[i].clone();
            if last {
                s.reverse();
            }
            at = s[1];
            want.push(s);
        }
        assert_eq!(got.strokes, want, "case {case}: {n} strokes");
    }
}

#[test]
fn fit_keeps_the_aspect_ratio_inside_the_margin() {
    let d = Drawing::new(vec![vec![[0.0, 0.0], [200.0, 100.0]]]);
    let f = d.fit_into(0.1, 0.1, 0.01, true).unwrap();
    let (lo, hi) = f.bounds().unwrap();
    assert!((hi[0] - lo[0] - 0.08).abs() < 1e-12);
    assert!((hi[1] - lo[1] - 0.04).abs() < 1e-12);
    assert!(lo[0] >= 0.01 - 1e-12 && hi[0] <= 0.09 + 1e-12);
    // y flipped: the first point (image top-left) maps to the top.
    assert!(f.strokes[0][0][1] > f.strokes[0][1][1]);
}

fn edge_map(width: usize, height: usize, on: impl Fn(usize, usize) -> bool) -> Vec<bool> {
    (0..width * height)
        .map(|i| on(i % width, i / width))
        .collect()
}

#[test]
fn tracing_covers_each_pixel_once_without_doubling_back() {
    // A one-pixel ring (a digital circle) and a diagonal staircase line.
    let (w, h) = (80, 60);
    let edges = edge_map(w, h, |x, y| {
        let (dx, dy) = (x as f64 - 30.0, y as f64 - 30.0);
        let r = (dx * dx + dy * dy).sqrt();
        let ring = (r - 20.0).abs() < 0.5;
        let stair = (55..75).contains(&x) && (y == (x - 55) / 2 + 10);
        ring || stair
    });
    let map = EdgeMap {
        width: w,
        height: h,
        edges: &edges,
    };
    let strokes = trace(&map);
    let pixels = edges.iter().filter(|e| **e).count();
    // Every pixel appears exactly once (a closed loop repeats only its first point at the end).
    let mut seen = vec![0u32; w * h];
    for s in &strokes {
        let closed = s.len() > 2 && s.first() == s.last();
        let n = if closed { s.len() - 1 } else { s.len() };
        for p in &s[..n] {
            seen[p[1] as usize * w + p[0] as usize] += 1;
        }
    }
    assert!(seen.iter().all(|&c| c <= 1), "a pixel is in two strokes");
    assert_eq!(seen.iter().filter(|&&c| c == 1).count(), pixels);
    // The ring is one closed stroke, the staircase one open stroke.
    assert_eq!(strokes.len(), 2, "{} strokes", strokes.len());
    let ring = strokes.iter().max_by_key(|s| s.len()).unwrap();
    let length: f64 = ring
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    let circumference = 2.0 * std::f64::consts::PI * 20.0;
    assert!(
        (length - circumference).abs() < 0.1 * circumference,
        "ring length {length}"
    );
}
