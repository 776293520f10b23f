//! Writes the benchmarks' pictures: `photo OUT.png` (the synthetic 1024×1024 photograph) or
//! `photo --dots OUT.png` (a 1000×1000 grid of 2,025 dots: a picture of about 2,000 strokes).
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [path] => urdraw_bench::synthetic_photo(1024, 1024).save(path)?,
        [flag, path] if flag == "--dots" => urdraw_bench::dots_picture().save(path)?,
        _ => return Err("usage: photo [--dots] OUT.png".into()),
    }
    Ok(())
}
