//! A 1024×1024 photograph to ordered strokes (issue 4's target: ≤ 150 ms): threshold, Canny,
//! thinning, tracing, fitting, simplification, merging, ordering; the same photograph's tone
//! as hatching and as 3,000 stippled dots; and the ordering alone of 10,000 seeded random
//! strokes (short segments and arcs over a 100 mm square).
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_bench::synthetic_photo;
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::picture::{self, PictureOptions, Style};
use urdraw_path::tone::StippleOptions;

fn paths(c: &mut Criterion) {
    let photo = synthetic_photo(1024, 1024);
    let options = PictureOptions::default();
    let pipeline = Pipeline::default();
    let strokes = picture::strokes(&photo, &options).expect("strokes");
    let ordered = pipeline.run(&Drawing::new(strokes)).expect("drawing");
    let stats = ordered.stats(Some(pipeline.origin_m));
    eprintln!(
        "photo: {} strokes, {} points, pen-down {:.3} m, pen-up {:.3} m",
        stats.strokes, stats.points, stats.pen_down_length, stats.pen_up_length
    );
    let mut group = c.benchmark_group("photo_1024");
    group.sample_size(10);
    group.bench_function("to_ordered_strokes", |b| {
        b.iter(|| {
            let strokes = picture::strokes(black_box(&photo), &options).expect("strokes");
            pipeline.run(&Drawing::new(strokes))
        })
    });
    for (name, style) in [
        (
            "hatch",
            Style::Hatch {
                levels: 3,
                pitch_m: 0.8e-3,
                blur_px: 0.0,
            },
        ),
        ("stipple", Style::Stipple(StippleOptions::default())),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                picture::styled_strokes(black_box(&photo), &style, &pipeline, 20_000, 2_000_000)
            })
        });
    }
    group.finish();

    // 10,000 strokes of two to four points, 0.5–5 mm long, uniform over 100 mm (xorshift).
    let mut state = 0x2545_F491_4F6C_DD1D_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let strokes: Vec<Vec<[f64; 2]>> = (0..10_000)
        .map(|_| {
            let (x, y) = (uniform() * 0.1, uniform() * 0.1);
            let (length, angle) = (
                0.5e-3 + uniform() * 4.5e-3,
                uniform() * std::f64::consts::TAU,
            );
            let points = 2 + (uniform() * 3.0) as usize;
            (0..points)
                .map(|k| {
                    let t = k as f64 / (points - 1) as f64 * length;
                    let bend = angle + t * 300.0;
                    [x + t * bend.cos(), y + t * bend.sin()]
                })
                .collect()
        })
        .collect();
    let drawing = Drawing::new(strokes);
    let ordered = drawing.ordered([0.0, 0.0], 20);
    eprintln!(
        "10,000 strokes: pen-up {:.3} m greedy, {:.3} m ordered",
        drawing.ordered([0.0, 0.0], 0).stats(None).pen_up_length,
        ordered.stats(None).pen_up_length
    );
    let mut group = c.benchmark_group("order");
    group.sample_size(10);
    group.bench_function("strokes_10k", |b| {
        b.iter(|| black_box(&drawing).ordered([0.0, 0.0], 20))
    });
    group.finish();
}

criterion_group!(benches, paths);
criterion_main!(benches);
