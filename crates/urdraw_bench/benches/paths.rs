//! A 1024×1024 photograph to ordered strokes (issue 4's target: ≤ 150 ms): threshold, Canny,
//! thinning, tracing, fitting, simplification, merging, ordering.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use urdraw_bench::synthetic_photo;
use urdraw_path::drawing::{Drawing, Pipeline};
use urdraw_path::picture::{self, PictureOptions};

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
    group.finish();
}

criterion_group!(benches, paths);
criterion_main!(benches);
