//! Writes the benchmarks' pictures: `photo OUT.png` (the synthetic 1024×1024 photograph) or
//! `photo --dots OUT.png` (a 1000×1000 grid of 2,025 dots: a picture of about 2,000 strokes).
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [path] => urdraw_bench::synthetic_photo(1024, 1024).save(path)?,
        [flag, path] if flag == "--dots" => image::GrayImage::from_fn(1000, 1000, |x, y| {
            let (cx, cy) = (f64::from(x / 22 * 22 + 11), f64::from(y / 22 * 22 + 11));
            let r = ((f64::from(x) + 0.5 - cx).powi(2) + (f64::from(y) + 0.5 - cy).powi(2)).sqrt();
            image::Luma([if r < 6.0 { 30 } else { 230 }])
        })
        .save(path)?,
        _ => return Err("usage: photo [--dots] OUT.png".into()),
    }
    Ok(())
}
