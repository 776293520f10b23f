//! Writes the benchmarks' synthetic 1024×1024 photograph to a PNG: `photo OUT.png`.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: photo OUT.png")?;
    urdraw_bench::synthetic_photo(1024, 1024).save(&path)?;
    Ok(())
}
