//! A std-only HTTP/1.1 server for the live view: `GET /` the page, `GET /events` the
//! server-sent events, `POST /stop`. One thread per connection, at most [`MAX_CONNECTIONS`]
//! at once; a request head over [`MAX_HEAD`] bytes, or one that has not arrived within
//! 5 s, is refused. It binds where it is told (the CLI's default is 127.0.0.1).

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::thread::JoinHandle;
use std::time::Duration;

use crate::Hub;

/// The page: one self-contained HTML file (three.js inlined), built by `assets/build.sh`.
pub const PAGE: &str = include_str!("../assets/live.html");
/// The most connections served at once.
pub const MAX_CONNECTIONS: usize = 64;
/// The largest request head, bytes.
pub const MAX_HEAD: usize = 16 * 1024;

/// The running server; dropping it stops accepting (open event streams end with the hub).
pub struct LiveServer {
    /// Where it listens.
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Listens on `addr` and serves `hub` until the returned server is dropped.
pub fn serve(addr: SocketAddr, hub: Arc<Hub>) -> std::io::Result<LiveServer> {
    let listener = TcpListener::bind(addr)?;
    listener.set_nonblocking(true)?;
    let addr = listener.local_addr()?;
    let stop = Arc::new(AtomicBool::new(false));
    let thread = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || accept_loop(&listener, &hub, &stop))
    };
    Ok(LiveServer {
        addr,
        stop,
        thread: Some(thread),
    })
}

fn accept_loop(listener: &TcpListener, hub: &Arc<Hub>, stop: &Arc<AtomicBool>) {
    let open = Arc::new(AtomicUsize::new(0));
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                if open.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
                    let mut stream = stream;
                    let _ = respond(
                        &mut stream,
                        "503 Service Unavailable",
                        "text/plain",
                        b"busy\n",
                    );
                    continue;
                }
                open.fetch_add(1, Ordering::SeqCst);
                let (hub, stop, open) = (Arc::clone(hub), Arc::clone(stop), Arc::clone(&open));
                std::thread::spawn(move || {
                    let _ = connection(stream, &hub, &stop);
                    open.fetch_sub(1, Ordering::SeqCst);
                });
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
}

/// A request's head: its method, its path and whether it came from another site's page.
struct Request {
    method: String,
    path: String,
    /// An `Origin` header that is not `http://` + the `Host` header: a page of another site
    /// (which a browser lets POST here) — its actions are refused.
    foreign: bool,
}

/// Reads the request head.
fn request_line(stream: &mut TcpStream) -> std::io::Result<Option<Request>> {
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    let mut head = Vec::new();
    let mut chunk = [0u8; 2048];
    while !head.windows(4).any(|w| w == b"\r\n\r\n") {
        if head.len() > MAX_HEAD {
            return Ok(None);
        }
        match stream.read(&mut chunk) {
            Ok(0) => return Ok(None),
            Ok(n) => head.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    let text = String::from_utf8_lossy(&head);
    let mut parts = text.lines().next().unwrap_or("").split_whitespace();
    let (Some(method), Some(path)) = (parts.next(), parts.next()) else {
        return Ok(None);
    };
    let header = |name: &str| {
        text.lines().skip(1).find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.trim()
                .eq_ignore_ascii_case(name)
                .then(|| v.trim().to_string())
        })
    };
    let foreign = match (header("origin"), header("host")) {
        (Some(origin), Some(host)) => origin != format!("http://{host}"),
        (Some(_), None) => true,
        (None, _) => false,
    };
    Ok(Some(Request {
        method: method.to_string(),
        path: path.to_string(),
        foreign,
    }))
}

fn respond(stream: &mut TcpStream, status: &str, kind: &str, body: &[u8]) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)?;
    stream.flush()
}

fn connection(mut stream: TcpStream, hub: &Arc<Hub>, stop: &AtomicBool) -> std::io::Result<()> {
    let _ = stream.set_nodelay(true);
    let Some(request) = request_line(&mut stream)? else {
        return respond(
            &mut stream,
            "400 Bad Request",
            "text/plain",
            b"bad request\n",
        );
    };
    let (method, path) = (request.method.as_str(), request.path.as_str());
    if method == "POST" && request.foreign {
        return respond(
            &mut stream,
            "403 Forbidden",
            "text/plain",
            b"refused: a page of another site may not stop or jog the robot\n",
        );
    }
    let (path, query) = path.split_once('?').unwrap_or((path, ""));
    match (method, path) {
        ("GET", "/replay") => {
            let wanted = query
                .split('&')
                .find_map(|kv| kv.strip_prefix("method="))
                .unwrap_or("");
            match hub.replay_of(wanted) {
                Some(doc) => respond(&mut stream, "200 OK", "application/json", doc.as_bytes()),
                None => respond(
                    &mut stream,
                    "404 Not Found",
                    "text/plain",
                    b"no such method\n",
                ),
            }
        }
        ("GET", "/" | "/index.html") => respond(
            &mut stream,
            "200 OK",
            "text/html; charset=utf-8",
            PAGE.as_bytes(),
        ),
        ("GET", "/events") => events(stream, hub, stop),
        ("POST", "/pendant") => match hub.pendant_act(query) {
            Ok(reply) => respond(
                &mut stream,
                "200 OK",
                "application/json",
                serde_json::json!({ "reply": reply }).to_string().as_bytes(),
            ),
            Err(why) => respond(
                &mut stream,
                "400 Bad Request",
                "application/json",
                serde_json::json!({ "error": why }).to_string().as_bytes(),
            ),
        },
        ("POST", "/stop") => {
            hub.request_stop();
            respond(
                &mut stream,
                "200 OK",
                "application/json",
                b"{\"stopping\":true}\n",
            )
        }
        ("GET", "/favicon.ico") => respond(&mut stream, "204 No Content", "text/plain", b""),
        _ => respond(&mut stream, "404 Not Found", "text/plain", b"not found\n"),
    }
}

/// The event stream: `hello`, then every event the hub sends, a comment every second when
/// there is none (so a closed page is noticed), until the page goes or the server stops.
fn events(mut stream: TcpStream, hub: &Arc<Hub>, stop: &AtomicBool) -> std::io::Result<()> {
    let (hello, queue) = hub.subscribe();
    stream.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: keep-alive\r\n\r\nretry: 500\n\n",
    )?;
    stream.write_all(hello.as_bytes())?;
    stream.flush()?;
    stream.set_write_timeout(Some(Duration::from_secs(5)))?;
    while !stop.load(Ordering::SeqCst) {
        match queue.recv_timeout(Duration::from_secs(1)) {
            Ok(text) => stream.write_all(text.as_bytes())?,
            Err(RecvTimeoutError::Timeout) => stream.write_all(b": keep-alive\n\n")?,
            Err(RecvTimeoutError::Disconnected) => break,
        }
        stream.flush()?;
    }
    Ok(())
}
