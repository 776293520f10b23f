//! Benchmarks only (see `benches/`): the synthetic test pictures they share, and the
//! pictures' plans.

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

/// A test picture's drawing, ready to time-parametrise: what the `trajectory` benchmarks
/// and the `plan_dots` example plan.
pub struct PicturePlan {
    /// The plan: the picture's ordered strokes on the default board, pen up 50 mm between.
    pub plan: urdraw_control::plan::Plan,
    /// The joints with the pen 50 mm above the first stroke's start (the plan's start).
    pub q_above: urdraw_kin::JointVector,
    /// How many strokes the picture gave.
    pub strokes: usize,
}

/// `picture` traced (default picture options), ordered, and placed on the default T's
/// board, for the UR5 with the pen `tool0_from_tcp`.
pub fn picture_plan(
    model: &urdraw_kin::DhModel,
    tool0_from_tcp: &urdraw_kin::Pose<urdraw_kin::Tool0, urdraw_kin::Tcp>,
    picture: &image::GrayImage,
) -> Result<PicturePlan, Box<dyn std::error::Error>> {
    use urdraw_control::{plan, task_t};
    use urdraw_kin::{JointVector, fk, ik};
    use urdraw_path::drawing::{Drawing, Pipeline};
    use urdraw_path::picture::{self, PictureOptions};
    let at = |q: &JointVector| fk::base_from_tcp(model, tool0_from_tcp, q).translation();
    let q = task_t::default_start_joints();
    let board = plan::board_from_points(&at(&q), &at(&task_t::default_end_joints()), None)?;
    let placement = plan::Placement {
        board,
        pen_rotation: plan::pen_down_rotation(&board),
        pen_up_m: 0.05,
        height_map: None,
    };
    let strokes = picture::strokes(picture, &PictureOptions::default())?;
    let ordered = Pipeline::default().run(&Drawing::new(strokes))?;
    let first = ordered
        .strokes
        .first()
        .and_then(|s| s.first())
        .ok_or("the picture has no strokes")?;
    let above = placement.pose_at(*first, 0.05);
    let (q_above, _) = ik::select_nearest(
        &ik::ik_tcp(model, tool0_from_tcp, &above, &q),
        &q,
        model.limits(),
        |_| true,
    )
    .ok_or("the pen above the first stroke is out of reach")?;
    Ok(PicturePlan {
        plan: plan::from_strokes(&placement, &ordered.strokes, &above),
        q_above,
        strokes: ordered.strokes.len(),
    })
}

/// `n` configurations, each joint uniform in [−π, π] (xorshift64, a fixed seed): the
/// kinematics benchmarks' inputs (`crates/urdraw_bench/ur_kin/harness.cpp` draws the same ones
/// for ur_kin.cpp, bit for bit).
pub fn random_configurations(n: usize) -> Vec<urdraw_kin::JointVector> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            urdraw_kin::JointVector::from_fn(|_, _| std::f64::consts::PI * (2.0 * next() - 1.0))
        })
        .collect()
}
