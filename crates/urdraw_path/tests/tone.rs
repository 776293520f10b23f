//! Hatching and stippling, judged from the strokes on the board alone: rendered with a pen,
//! blurred, against the picture's darkness blurred the same on the rectangle the picture is
//! fitted to (worked out here, not asked of the pipeline).
use image::{GrayImage, ImageBuffer, Luma};
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::picture::{Style, styled_strokes};
use urdraw_path::tone::{HATCH_ANGLES_DEG, StippleOptions};

/// Board raster resolution, m per pixel.
const RES_M: f64 = 0.1e-3;

/// A radial gradient: black at the centre, white at the rim and beyond.
fn radial(n: u32) -> GrayImage {
    GrayImage::from_fn(n, n, |x, y| {
        let half = f64::from(n) / 2.0;
        let r = (f64::from(x) + 0.5 - half).hypot(f64::from(y) + 0.5 - half) / half;
        Luma([(255.0 * r.min(1.0)).round() as u8])
    })
}

/// A photograph-like picture: a lit sphere on a graded background, a dark band with soft
/// edges, and a few discs of other greys (smooth tone and hard edges both).
fn photo_like(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let (u, v) = (f64::from(x) / f64::from(w), f64::from(y) / f64::from(h));
        let mut grey = 0.85 - 0.35 * v;
        let (dx, dy) = (u - 0.38, v - 0.45);
        let r = dx.hypot(dy) / 0.27;
        if r < 1.0 {
            // Lambertian shading, lit from the upper left.
            let z = (1.0 - r * r).sqrt();
            let light = (-dx / 0.27 * 0.5 - dy / 0.27 * 0.5 + z * 0.7).max(0.0);
            grey = 0.08 + 0.85 * light;
        }
        let band = ((u * 0.6 + v - 0.95) / 0.06).tanh();
        grey *= 0.65 + 0.35 * band;
        for (cx, cy, rad, g) in [(0.8, 0.25, 0.08, 0.3), (0.78, 0.75, 0.12, 0.55)] {
            if (u - cx).hypot(v - cy) < rad {
                grey = g;
            }
        }
        Luma([(255.0 * grey.clamp(0.0, 1.0)).round() as u8])
    })
}

/// The picture's frame fitted into the pipeline's rectangle less its margin, centred, y
/// flipped: `(scale m per pixel, offset m)`.
fn fitted(picture: &GrayImage, pipe: &Pipeline) -> (f64, [f64; 2]) {
    let (w, h) = (f64::from(picture.width()), f64::from(picture.height()));
    let room = [
        pipe.size_m[0] - 2.0 * pipe.margin_m,
        pipe.size_m[1] - 2.0 * pipe.margin_m,
    ];
    let scale = (room[0] / w).min(room[1] / h);
    let offset = [
        pipe.size_m[0] / 2.0 - scale * w / 2.0,
        pipe.size_m[1] / 2.0 + scale * h / 2.0,
    ];
    (scale, offset)
}

type Raster = ImageBuffer<Luma<f32>, Vec<f32>>;

/// The board rectangle as a raster at `RES_M`: `(columns, rows)`.
fn raster_size(pipe: &Pipeline) -> (u32, u32) {
    (
        (pipe.size_m[0] / RES_M).round() as u32,
        (pipe.size_m[1] / RES_M).round() as u32,
    )
}

/// Board pixel `(i, j)` (row 0 at y = 0) at its centre, m.
fn board_at(i: u32, j: u32) -> [f64; 2] {
    [(f64::from(i) + 0.5) * RES_M, (f64::from(j) + 0.5) * RES_M]
}

/// The picture's darkness at a board point (bilinear between pixel centres), `None` outside
/// its fitted frame.
fn darkness_at(picture: &GrayImage, (scale, offset): (f64, [f64; 2]), p: [f64; 2]) -> Option<f64> {
    let (w, h) = (picture.width() as usize, picture.height() as usize);
    let x = (p[0] - offset[0]) / scale;
    let y = (offset[1] - p[1]) / scale;
    if !(0.0..=w as f64).contains(&x) || !(0.0..=h as f64).contains(&y) {
        return None;
    }
    let fx = (x - 0.5).clamp(0.0, (w - 1) as f64);
    let fy = (y - 0.5).clamp(0.0, (h - 1) as f64);
    let (i, j) = (fx as usize, fy as usize);
    let (i1, j1) = ((i + 1).min(w - 1), (j + 1).min(h - 1));
    let (tx, ty) = (fx - i as f64, fy - j as f64);
    let d =
        |i: usize, j: usize| 1.0 - f64::from(picture.get_pixel(i as u32, j as u32).0[0]) / 255.0;
    let top = d(i, j) * (1.0 - tx) + d(i1, j) * tx;
    let bottom = d(i, j1) * (1.0 - tx) + d(i1, j1) * tx;
    Some(top * (1.0 - ty) + bottom * ty)
}

/// The strokes drawn with a round pen `width_m` wide: 1 where there is ink.
fn render(strokes: &[Vec<[f64; 2]>], width_m: f64, size: (u32, u32)) -> Raster {
    let mut ink = Raster::new(size.0, size.1);
    let r = width_m / 2.0 / RES_M;
    let mut stamp = |p: [f64; 2]| {
        let (cx, cy) = (p[0] / RES_M - 0.5, p[1] / RES_M - 0.5);
        let (x0, x1) = ((cx - r).floor().max(0.0) as u32, (cx + r).ceil() as u32);
        let (y0, y1) = ((cy - r).floor().max(0.0) as u32, (cy + r).ceil() as u32);
        for y in y0..=y1.min(size.1 - 1) {
            for x in x0..=x1.min(size.0 - 1) {
                if (f64::from(x) - cx).hypot(f64::from(y) - cy) <= r {
                    ink.put_pixel(x, y, Luma([1.0]));
                }
            }
        }
    };
    for stroke in strokes {
        stamp(stroke[0]);
        for pair in stroke.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / (RES_M / 2.0))
                .ceil()
                .max(1.0) as usize;
            for k in 1..=n {
                let t = k as f64 / n as f64;
                stamp([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            }
        }
    }
    ink
}

/// Pearson's r of two rasters over the pixels where `mask` holds.
fn pearson(a: &Raster, b: &Raster, mask: &[bool]) -> f64 {
    let pairs: Vec<(f64, f64)> = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .zip(mask)
        .filter(|(_, m)| **m)
        .map(|((x, y), _)| (f64::from(*x), f64::from(*y)))
        .collect();
    let n = pairs.len() as f64;
    let (mx, my) = pairs
        .iter()
        .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x / n, sy + y / n));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// The picture's darkness on the board raster (0 outside its frame) and the frame's mask.
fn darkness_raster(picture: &GrayImage, pipe: &Pipeline) -> (Raster, Vec<bool>) {
    let fit = fitted(picture, pipe);
    let size = raster_size(pipe);
    let mut mask = vec![false; (size.0 * size.1) as usize];
    let dark = Raster::from_fn(size.0, size.1, |i, j| {
        let d = darkness_at(picture, fit, board_at(i, j));
        mask[(j * size.0 + i) as usize] = d.is_some();
        Luma([d.unwrap_or(0.0) as f32])
    });
    (dark, mask)
}

/// The strokes of `style` on the default 100 mm board, as the pipeline places them.
fn placed(picture: &GrayImage, style: &Style) -> (Vec<Vec<[f64; 2]>>, Pipeline) {
    let (strokes, pipe) =
        styled_strokes(picture, style, &Pipeline::default(), 200_000, 2_000_000).unwrap();
    let drawing = pipe.run(&Drawing::new(strokes)).unwrap();
    (drawing.strokes, pipe)
}

/// σ = 2 mm on the board raster.
fn blurred(r: &Raster) -> Raster {
    imageproc::filter::gaussian_blur_f32(r, (2e-3 / RES_M) as f32)
}

const HATCH: Style = Style::Hatch {
    levels: 3,
    pitch_m: 0.8e-3,
    blur_px: 0.0,
};

#[test]
fn hatching_rendered_and_blurred_follows_the_pictures_darkness() {
    for (name, picture) in [("radial", radial(400)), ("photo", photo_like(480, 360))] {
        let (strokes, pipe) = placed(&picture, &HATCH);
        let ink = render(&strokes, 0.5e-3, raster_size(&pipe));
        let (dark, mask) = darkness_raster(&picture, &pipe);
        let r = pearson(&blurred(&ink), &blurred(&dark), &mask);
        assert!(
            r >= 0.85,
            "{name}: r = {r:.3} over {} strokes",
            strokes.len()
        );
        eprintln!("{name}: r = {r:.3}, {} strokes", strokes.len());
    }
}

#[test]
fn no_hatch_line_leaves_its_bands_region_by_more_than_0_3_mm() {
    for (name, picture) in [("radial", radial(400)), ("photo", photo_like(480, 360))] {
        let (strokes, pipe) = placed(&picture, &HATCH);
        let fit = fitted(&picture, &pipe);
        let size = raster_size(&pipe);
        // Each band's region on the board raster, and every pixel's distance to it.
        let distances: Vec<ImageBuffer<Luma<f64>, Vec<f64>>> = (0..3)
            .map(|band| {
                let threshold = (band as f64 + 0.5) / 3.0;
                let region = GrayImage::from_fn(size.0, size.1, |i, j| {
                    let inside =
                        darkness_at(&picture, fit, board_at(i, j)).is_some_and(|d| d >= threshold);
                    Luma([if inside { 255 } else { 0 }])
                });
                imageproc::distance_transform::euclidean_squared_distance_transform(&region)
            })
            .collect();
        let mut worst: f64 = 0.0;
        for stroke in &strokes {
            // The band: a serpentine starts and ends with one of its lines (each band has
            // its own angle; the joins between lines are at others).
            let band_of = |a: [f64; 2], b: [f64; 2]| {
                let angle = (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees();
                HATCH_ANGLES_DEG[..3].iter().position(|band_angle| {
                    let d = (angle - band_angle).rem_euclid(180.0);
                    !(0.5..=179.5).contains(&d)
                })
            };
            let n = stroke.len();
            let band = band_of(stroke[0], stroke[1]);
            assert!(
                band.is_some() && band == band_of(stroke[n - 2], stroke[n - 1]),
                "{name}: a stroke that does not start and end along one band's lines: {:?}",
                &stroke[..n.min(6)]
            );
            let band = band.unwrap();
            for pair in stroke.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.05e-3).ceil().max(1.0) as usize;
                for k in 0..=n {
                    let t = k as f64 / n as f64;
                    let p = [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
                    let (i, j) = ((p[0] / RES_M) as u32, (p[1] / RES_M) as u32);
                    let d = distances[band]
                        .get_pixel(i.min(size.0 - 1), j.min(size.1 - 1))
                        .0[0];
                    worst = worst.max(d.sqrt() * RES_M);
                }
            }
        }
        // The raster's own half pixel on top of the 0.3 mm.
        assert!(
            worst <= 0.3e-3 + RES_M,
            "{name}: {:.3} mm outside",
            worst * 1e3
        );
        eprintln!("{name}: at most {:.3} mm outside", worst * 1e3);
    }
}

#[test]
fn stipple_dots_are_taps_whose_blurred_density_follows_the_darkness() {
    for (name, picture) in [("radial", radial(400)), ("photo", photo_like(480, 360))] {
        let style = Style::Stipple(StippleOptions::default());
        let (strokes, pipe) = placed(&picture, &style);
        assert_eq!(strokes.len(), 3000, "{name}");
        assert!(
            strokes.iter().all(|s| s.len() == 1),
            "{name}: a dot that is not a tap"
        );
        let size = raster_size(&pipe);
        let mut density = Raster::new(size.0, size.1);
        for s in &strokes {
            let (i, j) = ((s[0][0] / RES_M) as u32, (s[0][1] / RES_M) as u32);
            let v = density.get_pixel(i, j).0[0];
            density.put_pixel(i, j, Luma([v + 1.0]));
        }
        let (dark, mask) = darkness_raster(&picture, &pipe);
        let r = pearson(&blurred(&density), &blurred(&dark), &mask);
        assert!(r >= 0.8, "{name}: r = {r:.3}");
        eprintln!("{name}: r = {r:.3}");
    }
}

#[test]
fn tone_settings_out_of_range_are_refused_naming_the_value() {
    use urdraw_path::tone::{HatchOptions, hatch, stipple};
    let picture = radial(64);
    let hatch_err = |o: HatchOptions| hatch(&picture, &o, 1000, 100_000).unwrap_err().to_string();
    let ok = HatchOptions {
        levels: 3,
        pitch_px: 2.0,
        blur_px: 0.0,
        join_tolerance_px: 0.5,
    };
    assert_eq!(
        hatch_err(HatchOptions { levels: 9, ..ok }),
        "levels must be 1 to 8, got 9"
    );
    assert_eq!(
        hatch_err(HatchOptions {
            blur_px: -1.0,
            ..ok
        }),
        "the blur must be 0 to 200 pixels, got -1"
    );
    assert!(
        hatch_err(HatchOptions {
            pitch_px: 1e-6,
            ..ok
        })
        .contains("raise the pitch")
    );
    assert_eq!(
        hatch(&picture, &ok, 3, 100_000).unwrap_err().to_string(),
        "the strokes are over 3 (raise it with --max-strokes)"
    );
    let stipple_err = |o: StippleOptions| stipple(&picture, &o, 1000).unwrap_err().to_string();
    assert_eq!(
        stipple_err(StippleOptions {
            dots: 0,
            ..Default::default()
        }),
        "dots must be at least 1, got 0"
    );
    assert_eq!(
        stipple_err(StippleOptions {
            dots: 1001,
            ..Default::default()
        }),
        "the dots are over 1000 (raise it with --max-strokes)"
    );
    let white = GrayImage::from_pixel(32, 32, Luma([255]));
    assert_eq!(
        stipple(&white, &StippleOptions::default(), 5000)
            .unwrap_err()
            .to_string(),
        "the picture has no dark pixel to stipple"
    );
}
