//! Small helpers of the server's threads.

use std::io::{ErrorKind, Write};
use std::net::TcpStream;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Locks, recovering from a poisoned lock (a panicked thread must not take the server down).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

pub(crate) fn peer(stream: &TcpStream) -> String {
    stream
        .peer_addr()
        .map(|a| a.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Whether a socket call that failed with `e` only has to be tried again: nothing was ready
/// yet (`WouldBlock`, a time-out), or a signal interrupted it — on Linux a socket call with
/// a time-out fails so after the process was stopped and continued (`SIGSTOP`, `SIGCONT`),
/// even without a signal handler (signal(7)).
pub(crate) fn retry(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
    )
}

/// Writes all of `bytes` to a non-blocking socket, retrying a full send buffer for up to 2 s.
pub(crate) fn send(stream: &mut TcpStream, bytes: &[u8]) -> std::io::Result<()> {
    // Replies must arrive whole: retry a full send buffer for a while.
    let mut at = 0;
    let deadline = Instant::now() + Duration::from_secs(2);
    while at < bytes.len() {
        match stream.write(&bytes[at..]) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => at += n,
            Err(e) if retry(&e) && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_micros(200))
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
