//! `urdraw report RUN_DIR`: rebuilds the HTML report of a saved run.

use anyhow::{Context, Result};

use crate::args::ReportArgs;

/// Reads summary.json and every run.jsonl through the run record, writes the report.
pub fn report(args: ReportArgs) -> Result<()> {
    let run = urdraw_record::load(&args.run_dir)?;
    let html = urdraw_report::render(&run)?;
    let path = args.out.unwrap_or_else(|| args.run_dir.join("report.html"));
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))?;
    outln!("{}", path.display())?;
    Ok(())
}
