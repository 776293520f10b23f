//! `urdraw report RUN_DIR`: rebuilds the HTML report of a saved run, or with `--serve` shows
//! it in the live view's 3-D page with a time scrubber.

use anyhow::{Context, Result, anyhow};

use crate::args::ReportArgs;

/// Reads summary.json and streams every run.jsonl through the run record, writes the report
/// (or serves the run until interrupted).
pub fn report(args: ReportArgs) -> Result<()> {
    if let Some(addr) = args.serve {
        let replay = urdraw_live::replay::load(&args.run_dir)?;
        let hub = urdraw_live::Hub::replay(replay);
        let server = urdraw_live::http::serve(addr, hub)
            .map_err(|e| anyhow!("--serve {addr}: cannot listen there: {e}"))?;
        outln!("http://{}/", server.addr)?;
        errln!(
            "urdraw: serving {} on http://{}/ until interrupted (Ctrl-C)",
            args.run_dir.display(),
            server.addr
        );
        crate::signals::handle().context("cannot handle SIGINT and SIGTERM")?;
        loop {
            std::thread::sleep(std::time::Duration::from_millis(20));
            if let Some(signal) = crate::signals::received() {
                errln!("urdraw: {signal}: the server stops");
                return Ok(());
            }
        }
    }
    let html = urdraw_report::render_dir(&args.run_dir)?;
    let path = args.out.unwrap_or_else(|| args.run_dir.join("report.html"));
    crate::files::write(&path, html)?;
    outln!("{}", path.display())?;
    Ok(())
}
