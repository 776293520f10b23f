//! `urdraw report RUN_DIR`: rebuilds the HTML report of a saved run.

use anyhow::{Context, Result};

use crate::args::ReportArgs;

/// Reads summary.json and streams every run.jsonl through the run record, writes the report.
pub fn report(args: ReportArgs) -> Result<()> {
    let html = urdraw_report::render_dir(&args.run_dir)?;
    let path = args.out.unwrap_or_else(|| args.run_dir.join("report.html"));
    std::fs::write(&path, html).with_context(|| format!("cannot write {}", path.display()))?;
    outln!("{}", path.display())?;
    Ok(())
}
