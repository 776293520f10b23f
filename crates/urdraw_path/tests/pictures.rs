//! The picture test set, generated here: shapes rendered into PNGs, traced back, compared
//! with their true (analytic) edges.

use image::{GrayImage, Luma};
use urdraw_path::drawing::{Drawing, rdp, segment_distance};
use urdraw_path::picture::{self, PictureOptions};

/// A filled primitive: a circle or a rotated rectangle.
#[derive(Clone, Copy)]
enum Prim {
    Circle {
        c: [f64; 2],
        r: f64,
    },
    /// Centre, half sizes, rotation (rad).
    Rect {
        c: [f64; 2],
        half: [f64; 2],
        angle: f64,
    },
}

impl Prim {
    /// Signed distance (negative inside).
    fn sdf(&self, p: [f64; 2]) -> f64 {
        match *self {
            Prim::Circle { c, r } => ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt() - r,
            Prim::Rect { c, half, angle } => {
                let (s, co) = angle.sin_cos();
                let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
                let (u, v) = (
                    (dx * co + dy * s).abs() - half[0],
                    (-dx * s + dy * co).abs() - half[1],
                );
                let outside = (u.max(0.0).powi(2) + v.max(0.0).powi(2)).sqrt();
                outside + u.max(v).min(0.0)
            }
        }
    }
    /// Boundary points about 0.25 px apart, each with the length it stands for.
    fn boundary(&self) -> Vec<([f64; 2], f64)> {
        match *self {
            Prim::Circle { c, r } => {
                let n = (std::f64::consts::TAU * r / 0.25).ceil() as usize;
                let step = std::f64::consts::TAU * r / n as f64;
                (0..n)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / n as f64;
                        ([c[0] + r * a.cos(), c[1] + r * a.sin()], step)
                    })
                    .collect()
            }
            Prim::Rect { c, half, angle } => {
                let (s, co) = angle.sin_cos();
                let corners =
                    [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]].map(|[a, b]: [f64; 2]| {
                        let (u, v) = (a * half[0], b * half[1]);
                        [c[0] + u * co - v * s, c[1] + u * s + v * co]
                    });
                let mut out = Vec::new();
                for k in 0..4 {
                    let (a, b) = (corners[k], corners[(k + 1) % 4]);
                    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                    let n = (len / 0.25).ceil() as usize;
                    for j in 0..n {
                        let t = (j as f64 + 0.5) / n as f64;
                        out.push((
                            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
                            len / n as f64,
                        ));
                    }
                }
                out
            }
        }
    }
}

struct Shape {
    name: &'static str,
    prims: Vec<Prim>,
}

impl Shape {
    fn sdf(&self, p: [f64; 2]) -> f64 {
        self.prims
            .iter()
            .map(|q| q.sdf(p))
            .fold(f64::INFINITY, f64::min)
    }
    /// The union's boundary: each primitive's boundary points not inside another primitive.
    fn edge(&self) -> Vec<([f64; 2], f64)> {
        let mut out = Vec::new();
        for (i, prim) in self.prims.iter().enumerate() {
            for (p, w) in prim.boundary() {
                if self
                    .prims
                    .iter()
                    .enumerate()
                    .all(|(j, q)| j == i || q.sdf(p) > 1e-9)
                {
                    out.push((p, w));
                }
            }
        }
        out
    }
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Prim {
    Prim::Rect {
        c: [(x0 + x1) / 2.0, (y0 + y1) / 2.0],
        half: [(x1 - x0) / 2.0, (y1 - y0) / 2.0],
        angle: 0.0,
    }
}

fn shapes() -> Vec<Shape> {
    vec![
        Shape {
            name: "circle",
            prims: vec![Prim::Circle {
                c: [128.0, 128.0],
                r: 70.0,
            }],
        },
        Shape {
            name: "two circles",
            prims: vec![
                Prim::Circle {
                    c: [70.0, 80.0],
                    r: 40.0,
                },
                Prim::Circle {
                    c: [180.0, 170.0],
                    r: 50.0,
                },
            ],
        },
        Shape {
            name: "square",
            prims: vec![rect(60.0, 60.0, 190.0, 190.0)],
        },
        Shape {
            name: "line",
            prims: vec![Prim::Rect {
                c: [128.0, 128.0],
                half: [90.0, 6.0],
                angle: 0.5,
            }],
        },
        Shape {
            name: "letter L",
            prims: vec![
                rect(60.0, 40.0, 90.0, 210.0),
                rect(90.0, 180.0, 190.0, 210.0),
            ],
        },
        Shape {
            name: "letter T",
            prims: vec![
                rect(40.0, 40.0, 216.0, 70.0),
                rect(113.0, 70.0, 143.0, 216.0),
            ],
        },
        Shape {
            name: "letter H",
            prims: vec![
                rect(50.0, 40.0, 80.0, 216.0),
                rect(176.0, 40.0, 206.0, 216.0),
                rect(80.0, 113.0, 176.0, 143.0),
            ],
        },
        Shape {
            name: "letter O",
            prims: vec![Prim::Circle {
                c: [128.0, 128.0],
                r: 90.0,
            }],
        },
    ]
}

fn render(shape: &Shape) -> GrayImage {
    GrayImage::from_fn(256, 256, |x, y| {
        if shape.sdf([x as f64 + 0.5, y as f64 + 0.5]) < 0.0 {
            Luma([20])
        } else {
            Luma([235])
        }
    })
}

fn distance_to_strokes(p: &[f64; 2], strokes: &[Vec<[f64; 2]>]) -> f64 {
    strokes
        .iter()
        .flat_map(|s| {
            if s.len() == 1 {
                vec![segment_distance(p, &s[0], &s[0])]
            } else {
                s.windows(2)
                    .map(|w| segment_distance(p, &w[0], &w[1]))
                    .collect()
            }
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn traced_pictures_match_their_true_edges() {
    let dir = std::env::temp_dir().join(format!("urdraw-pictures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for shape in shapes() {
        // Through a real PNG file, as a user's picture would come. Pixel (x, y) covers
        // [x, x+1) × [y, y+1); traced points are pixel indices, so shift by half a pixel.
        let path = dir.join(format!("{}.png", shape.name.replace(' ', "_")));
        render(&shape).save(&path).unwrap();
        let gray = picture::load_gray(&path, picture::DEFAULT_MAX_PIXELS).unwrap();
        let raw = picture::strokes(&gray, &PictureOptions::default()).unwrap();
        let strokes: Vec<Vec<[f64; 2]>> = raw
            .iter()
            .map(|s| {
                rdp(s, 0.5)
                    .iter()
                    .map(|p| [p[0] + 0.5, p[1] + 0.5])
                    .collect()
            })
            .collect();
        // 1. Strokes lie within a pixel of the true edge (vertices and segment midpoints).
        let mut worst: f64 = 0.0;
        for s in &strokes {
            for (k, p) in s.iter().enumerate() {
                worst = worst.max(shape.sdf(*p).abs());
                if let Some(q) = s.get(k + 1) {
                    worst = worst.max(shape.sdf([(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]).abs());
                }
            }
        }
        assert!(
            worst <= 1.0,
            "{}: a stroke is {worst:.2} px from the true edge",
            shape.name
        );
        // 2. They cover at least 95% of the true edge (by length).
        let edge = shape.edge();
        let total: f64 = edge.iter().map(|(_, w)| w).sum();
        let covered: f64 = edge
            .iter()
            .filter(|(p, _)| distance_to_strokes(p, &strokes) <= 1.0)
            .map(|(_, w)| w)
            .sum();
        assert!(
            covered / total >= 0.95,
            "{}: coverage {:.3}",
            shape.name,
            covered / total
        );
        // 3. Pen-down length within 10% of the true edge length: nothing is traced twice.
        let length = Drawing::new(strokes.clone()).stats(None).pen_down_length;
        let ratio = length / total;
        assert!(
            (ratio - 1.0).abs() <= 0.10,
            "{}: pen-down {length:.1} px vs edge {total:.1} px",
            shape.name
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn canny_thresholds_are_checked_before_imageproc_sees_them() {
    // A circle, so that edges exist; a low threshold of 0 once panicked inside imageproc.
    let gray = render(&shapes()[0]);
    for (low, high) in [
        (0.0, 0.0),
        (0.0, 10.0),
        (-5.0, 10.0),
        (20.0, 10.0),
        (f32::NAN, 10.0),
    ] {
        let options = PictureOptions {
            canny_low: low,
            canny_high: high,
            ..PictureOptions::default()
        };
        let e = picture::strokes(&gray, &options).unwrap_err();
        assert!(
            e.to_string().contains("0 < low <= high"),
            "{low}, {high}: {e}"
        );
    }
    let options = PictureOptions {
        canny_low: 0.5,
        canny_high: 0.5,
        ..PictureOptions::default()
    };
    assert!(!picture::strokes(&gray, &options).unwrap().is_empty());
}
