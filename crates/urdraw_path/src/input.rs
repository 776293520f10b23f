//! Reading a source file, where `-` is standard input (as in every Unix tool).

use std::io::Read;
use std::path::Path;

/// Whether `path` names standard input.
pub(crate) fn is_stdin(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Standard input, at most `max_bytes` (refused beyond, before more is held).
pub(crate) fn read_stdin(max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    std::io::stdin()
        .lock()
        .take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::other(format!(
            "standard input holds over {max_bytes} bytes"
        )));
    }
    Ok(bytes)
}
