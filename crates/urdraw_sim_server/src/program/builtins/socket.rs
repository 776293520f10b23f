//! The socket builtins: a program's sockets to the client that sent it.

use std::collections::HashMap;
use std::io::Read;
use std::net::{IpAddr, SocketAddr, TcpStream};
use std::time::Duration;

use urdraw_ur::script::Value;

use crate::program::builtins::args::number;
use crate::program::runner::{Runner, ScriptSocket};
use crate::util::{lock, retry, send};

/// Sockets a program may have open at once.
pub const MAX_SOCKETS: usize = 8;
/// How long `socket_open` waits for the client to accept.
pub const SOCKET_CONNECT_TIMEOUT: Duration = Duration::from_millis(500);

impl Runner {
    /// `socket_open`, `socket_close`, `socket_send_int`, `socket_send_string`,
    /// `socket_send_line`, `socket_read_binary_integer`: sandboxed, a program reaches only the
    /// address of the client that sent it; reads consume ticks while they wait. `None` for a
    /// name that is none of them.
    pub(super) fn call_socket(
        &mut self,
        name: &str,
        args: &[Value],
        kw: &HashMap<String, Value>,
    ) -> Option<Result<Value, String>> {
        let text = |k: &str, i: usize, default: &str| -> Result<String, String> {
            match kw.get(k).or_else(|| args.get(i)) {
                None => Ok(default.to_string()),
                Some(Value::Str(s)) => Ok(s.clone()),
                Some(v) => Err(format!("`{k}` is a string, got {v}")),
            }
        };
        (|| -> Result<Option<Value>, String> {
            let value: Result<Value, String> = match name {
                "socket_open" => {
                    let address = text("address", 0, "")?;
                    let port = number(args, kw, 1, "port", -1.0)?;
                    let socket_name = text("socket_name", 2, "socket_0")?;
                    if !(1.0..=65535.0).contains(&port) || port.fract() != 0.0 {
                        return Err(format!("port {port} is not a TCP port"));
                    }
                    let ip: IpAddr = match address.parse() {
                        Ok(ip) => ip,
                        Err(_) => {
                            log::warn!("socket_open: `{address}` is not an IP address; refused");
                            return Ok(Some(Value::Bool(false)));
                        }
                    };
                    if self.client != Some(ip) {
                        log::warn!(
                            "socket_open: {address} is not the address of the client that sent the program; refused"
                        );
                        return Ok(Some(Value::Bool(false)));
                    }
                    let mut sockets = lock(&self.sockets);
                    if !sockets.contains_key(&socket_name) && sockets.len() >= MAX_SOCKETS {
                        return Err(format!("at most {MAX_SOCKETS} sockets are open at once"));
                    }
                    let addr = SocketAddr::new(ip, port as u16);
                    let opened = TcpStream::connect_timeout(&addr, SOCKET_CONNECT_TIMEOUT)
                        .and_then(|stream| {
                            stream.set_nodelay(true)?;
                            stream.set_nonblocking(true)?;
                            Ok(stream)
                        });
                    Ok(Value::Bool(match opened {
                        Ok(stream) => {
                            sockets.insert(
                                socket_name,
                                ScriptSocket {
                                    stream,
                                    received: Vec::new(),
                                },
                            );
                            true
                        }
                        Err(_) => false,
                    }))
                }
                "socket_close" => {
                    let socket_name = text("socket_name", 0, "socket_0")?;
                    if let Some(s) = lock(&self.sockets).remove(&socket_name) {
                        let _ = s.stream.shutdown(std::net::Shutdown::Both);
                    }
                    Ok(Value::None)
                }
                "socket_send_int" | "socket_send_string" | "socket_send_line" => {
                    let value = args.first().ok_or("`value` is missing")?;
                    let socket_name = text("socket_name", 1, "socket_0")?;
                    let bytes = match (name, value) {
                        ("socket_send_int", v) => {
                            let n = v.number().ok_or_else(|| format!("`value` is a number, got {v}"))?;
                            (n as i32).to_be_bytes().to_vec()
                        }
                        ("socket_send_line", v) => format!("{v}\n").into_bytes(),
                        (_, v) => v.to_string().into_bytes(),
                    };
                    let mut sockets = lock(&self.sockets);
                    let Some(s) = sockets.get_mut(&socket_name) else {
                        return Ok(Some(Value::Bool(false)));
                    };
                    Ok(Value::Bool(send(&mut s.stream, &bytes).is_ok()))
                }
                // A list: the count read, then the integers (big-endian int32); `[0, …]` when
                // `timeout` (s) passed first; 0 waits without end.
                "socket_read_binary_integer" => {
                    let count = number(args, kw, 0, "number", 1.0)?;
                    if !(1.0..=30.0).contains(&count) || count.fract() != 0.0 {
                        return Err(format!("number is 1–30, got {count}"));
                    }
                    let count = count as usize;
                    let socket_name = text("socket_name", 1, "socket_0")?;
                    let timeout_secs = number(args, kw, 2, "timeout", 2.0)?;
                    let ticks = (timeout_secs > 0.0).then(|| (timeout_secs / self.period()).ceil() as u64);
                    let failed = || Value::List(vec![Value::Number(0.0); count + 1]);
                    let mut waited = 0u64;
                    loop {
                        {
                            let mut sockets = lock(&self.sockets);
                            let Some(s) = sockets.get_mut(&socket_name) else {
                                return Ok(Some(failed()));
                            };
                            let mut chunk = [0u8; 4096];
                            // At most 64 KiB waits here; beyond it the client is held back by TCP.
                            while s.received.len() < 1 << 16 {
                                match s.stream.read(&mut chunk) {
                                    Ok(0) => {
                                        sockets.remove(&socket_name);
                                        return Ok(Some(failed()));
                                    }
                                    Ok(n) => s.received.extend_from_slice(&chunk[..n]),
                                    Err(e) if retry(&e) => break,
                                    Err(_) => {
                                        sockets.remove(&socket_name);
                                        return Ok(Some(failed()));
                                    }
                                }
                            }
                            if s.received.len() >= 4 * count {
                                let mut out = vec![Value::Number(count as f64)];
                                out.extend(s.received.drain(..4 * count).collect::<Vec<u8>>().chunks(4).map(|b| {
                                    Value::Number(f64::from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])))
                                }));
                                return Ok(Some(Value::List(out)));
                            }
                        }
                        if ticks.is_some_and(|t| waited >= t) {
                            return Ok(Some(failed()));
                        }
                        waited += 1;
                        if !self.idle_tick()? {
                            return Ok(Some(failed()));
                        }
                    }
                }
                _ => return Ok(None),
            };
            value.map(Some)
        })()
        .transpose()
    }
}
