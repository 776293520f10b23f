//! What the CLI's tests share: running the binary, and temporary folders that go away.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// A JSON array of numbers.
pub fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{v} is not an array"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("{x} is not a number")))
        .collect()
}

/// Runs `urdraw ARGS` to its end.
pub fn urdraw(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_urdraw"))
        .args(args)
        .output()
        .expect("run urdraw")
}

/// `urdraw ARGS`'s standard output as one JSON document; the run must succeed.
pub fn json_of(args: &[&str]) -> Value {
    let out = urdraw(args);
    assert!(
        out.status.success(),
        "urdraw {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// Asserts a failure with exit status 2 and a single-line message containing `needle`.
pub fn assert_fails(args: &[&str], needle: &str) {
    let out = urdraw(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "urdraw {args:?}: {stderr}");
    assert!(
        stderr.contains(needle),
        "urdraw {args:?}: `{stderr}` lacks `{needle}`"
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
}

/// A new, empty folder `urdraw-NAME-PID` in the temporary directory, removed with everything
/// in it when the test is done with it (dropped, also when the test fails).
pub struct TempDir(PathBuf);

/// A new, empty [`TempDir`] for test `name`'s files (its runs' `--out`, its inputs).
pub fn out_dir(name: &str) -> TempDir {
    TempDir::new(name)
}

impl TempDir {
    pub fn new(name: &str) -> TempDir {
        // Unique in the process (two tests may take one name), and across processes.
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("urdraw-{name}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create a temporary folder");
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<OsStr> for TempDir {
    fn as_ref(&self) -> &OsStr {
        self.0.as_os_str()
    }
}
