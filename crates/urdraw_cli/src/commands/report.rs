//! `urdraw report RUN_DIR`: rebuilds the HTML report of a saved run.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// `urdraw report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A run directory written by `urdraw draw ... --out DIR`.
    pub run_dir: PathBuf,
    /// Where to write the report (default RUN_DIR/report.html).
    #[arg(long, value_name = "FILE.html")]
    pub out: Option<PathBuf>,
}

/// Reads summary.json and every run.jsonl, writes the report.
pub fn report(args: ReportArgs) -> Result<()> {
    let run = urdraw_report::load_dir(&args.run_dir)?;
    let html = urdraw_report::render(&run)?;
    let path = args.out.unwrap_or_else(|| args.run_dir.join("report.html"));
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))?;
    println!("{}", path.display());
    Ok(())
}
