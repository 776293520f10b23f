//! Benchmarks only (see `benches/`), and the synthetic test photograph they share.

/// A deterministic 8-bit "photograph": a lit background gradient, overlapping shaded
/// ellipses, a striped texture patch and pixel noise, so that thresholding and Canny find
/// outlines of many sizes, as in a real photo.
pub fn synthetic_photo(width: u32, height: u32) -> image::GrayImage {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 56) as f64 / 255.0 - 0.5
    };
    let (w, h) = (f64::from(width), f64::from(height));
    let ellipses: Vec<(f64, f64, f64, f64, f64, f64)> = (0..40)
        .map(|k| {
            let k = f64::from(k);
            let cx = w * (0.5 + 0.4 * (k * 1.7).sin());
            let cy = h * (0.5 + 0.4 * (k * 2.3).cos());
            let rx = w * (0.03 + 0.08 * (0.5 + 0.5 * (k * 0.9).sin()));
            let ry = h * (0.03 + 0.08 * (0.5 + 0.5 * (k * 1.3).cos()));
            let angle = k * 0.7;
            let shade = 0.5 + 0.5 * (k * 1.1).sin();
            (cx, cy, rx, ry, angle, shade)
        })
        .collect();
    image::GrayImage::from_fn(width, height, |x, y| {
        let (fx, fy) = (f64::from(x), f64::from(y));
        let mut v = 0.35 + 0.4 * (fx / w) * (1.0 - fy / h);
        for &(cx, cy, rx, ry, angle, shade) in &ellipses {
            let (s, c) = f64::sin_cos(angle);
            let (dx, dy) = (fx - cx, fy - cy);
            let (u, t) = ((dx * c + dy * s) / rx, (-dx * s + dy * c) / ry);
            if u * u + t * t < 1.0 {
                v = 0.6 * v + 0.4 * shade;
            }
        }
        if fx > 0.7 * w && fy > 0.7 * h {
            v += 0.25 * (fx * 0.15).sin();
        }
        v += 0.06 * noise();
        image::Luma([(v.clamp(0.0, 1.0) * 255.0) as u8])
    })
}

/// The benchmarks' many-stroke picture: a 1000×1000 grid of 45 × 45 dots of 6 px radius, 22 px
/// apart, which the picture pipeline makes 2,116 strokes (`photo --dots`).
pub fn dots_picture() -> image::GrayImage {
    image::GrayImage::from_fn(1000, 1000, |x, y| {
        let (cx, cy) = (f64::from(x / 22 * 22 + 11), f64::from(y / 22 * 22 + 11));
        let r = ((f64::from(x) + 0.5 - cx).powi(2) + (f64::from(y) + 0.5 - cy).powi(2)).sqrt();
        image::Luma([if r < 6.0 { 30 } else { 230 }])
    })
}
