//! The files urdraw reads and writes by name, where `-` is standard input or output, as in
//! every Unix tool (`urdraw paths svg logo.svg --json - | jq …`).

use std::io::{Read, Write};
use std::path::Path;

use anyhow::{Context, Result};

/// Whether `path` names standard input or output.
pub fn is_std(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Writes `bytes` to `path`, or to standard output for `-`.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    if is_std(path) {
        let mut out = std::io::stdout().lock();
        return out
            .write_all(bytes.as_ref())
            .and_then(|()| out.flush())
            .map_err(|e| crate::error::Stdout(e).into());
    }
    std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}

/// The most a text file read by name may hold (a spline's points, taught joints, a model).
const MAX_TEXT_BYTES: u64 = 64 << 20;

/// The text of `path`, or of standard input for `-`; at most 64 MB.
pub fn read_to_string(path: &Path) -> Result<String> {
    let mut bytes = Vec::new();
    let read = if is_std(path) {
        std::io::stdin()
            .lock()
            .take(MAX_TEXT_BYTES + 1)
            .read_to_end(&mut bytes)
    } else {
        std::fs::File::open(path).and_then(|f| f.take(MAX_TEXT_BYTES + 1).read_to_end(&mut bytes))
    };
    let name = if is_std(path) {
        "standard input".to_string()
    } else {
        path.display().to_string()
    };
    read.with_context(|| format!("cannot read {name}"))?;
    if bytes.len() as u64 > MAX_TEXT_BYTES {
        anyhow::bail!("{name} holds over {MAX_TEXT_BYTES} bytes: refused");
    }
    String::from_utf8(bytes).with_context(|| format!("{name} is not UTF-8 text"))
}
