//! A small blocking RTDE client on the codec, with the strict checks of UR's official client
//! (reply lengths, type strings, `NOT_FOUND`). The `ur://HOST` backend builds on it.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

use urdraw_ur::rtde::{self, DataType, Package, Value};

/// Why the client stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// The network failed or timed out.
    #[error("RTDE connection: {}", io_text(.0))]
    Io(#[from] std::io::Error),
    /// The controller sent something that is not RTDE.
    #[error("RTDE protocol: {0}")]
    Protocol(#[from] rtde::RtdeError),
    /// The controller refused or answered unexpectedly.
    #[error("RTDE: {0}")]
    Refused(String),
}

/// A connected RTDE client.
pub struct RtdeClient {
    stream: TcpStream,
    buffer: Vec<u8>,
    output_types: Vec<DataType>,
    /// The controller's version, once asked.
    pub version: Option<[u32; 4]>,
}

impl RtdeClient {
    /// Connects, negotiates protocol version 2 and reads the controller version. Reads time
    /// out after `timeout`.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<RtdeClient, ClientError> {
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_read_timeout(Some(timeout))?;
        stream.set_nodelay(true)?;
        let mut c = RtdeClient {
            stream,
            buffer: Vec::new(),
            output_types: Vec::new(),
            version: None,
        };
        c.send(&Package::RequestProtocolVersion(2))?;
        match c.recv_raw()? {
            r if r.len() != 4 => {
                return Err(ClientError::Refused(format!(
                    "V reply of {} bytes",
                    r.len()
                )));
            }
            r if rtde::decode(&r, false)? != Package::ProtocolVersionReply(true) => {
                return Err(ClientError::Refused("protocol version 2 refused".into()));
            }
            _ => {}
        }
        c.send(&Package::GetUrControlVersion)?;
        match rtde::decode(&c.recv_raw()?, false)? {
            Package::UrControlVersion(v) => c.version = Some(v),
            other => return Err(ClientError::Refused(format!("v answered with {other:?}"))),
        }
        Ok(c)
    }

    fn send(&mut self, p: &Package) -> Result<(), ClientError> {
        self.stream.write_all(&p.encode())?;
        Ok(())
    }

    fn recv_raw(&mut self) -> Result<Vec<u8>, ClientError> {
        loop {
            if let Some(size) = rtde::frame_size(&self.buffer)?
                && self.buffer.len() >= size
            {
                return Ok(self.buffer.drain(..size).collect());
            }
            let mut chunk = [0u8; 4096];
            let n = match self.stream.read(&mut chunk) {
                // Stopped and continued (Ctrl-Z, `fg`): a read with a time-out fails so.
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                read => read?,
            };
            if n == 0 {
                return Err(ClientError::Io(std::io::ErrorKind::UnexpectedEof.into()));
            }
            self.buffer.extend_from_slice(&chunk[..n]);
        }
    }

    /// Sets up the output recipe; every name must be known.
    pub fn setup_outputs(
        &mut self,
        frequency: f64,
        names: &[&str],
    ) -> Result<Vec<DataType>, ClientError> {
        self.send(&Package::SetupOutputs {
            frequency,
            names: names.iter().map(|s| s.to_string()).collect(),
        })?;
        match rtde::decode(&self.recv_raw()?, false)? {
            Package::OutputsReply { types, .. } => {
                let parsed: Option<Vec<DataType>> =
                    types.iter().map(|t| DataType::parse(t)).collect();
                let parsed = parsed
                    .ok_or_else(|| ClientError::Refused(format!("output types {types:?}")))?;
                if parsed.len() != names.len() {
                    return Err(ClientError::Refused(format!(
                        "{} types for {} names",
                        parsed.len(),
                        names.len()
                    )));
                }
                self.output_types = parsed.clone();
                Ok(parsed)
            }
            other => Err(ClientError::Refused(format!("O answered with {other:?}"))),
        }
    }

    /// Sets up an input recipe; returns its id (every name must be a free input).
    pub fn setup_inputs(&mut self, names: &[&str]) -> Result<(u8, Vec<DataType>), ClientError> {
        self.send(&Package::SetupInputs(
            names.iter().map(|s| s.to_string()).collect(),
        ))?;
        match rtde::decode(&self.recv_raw()?, false)? {
            Package::InputsReply { recipe, types } if recipe > 0 => {
                let parsed: Option<Vec<DataType>> =
                    types.iter().map(|t| DataType::parse(t)).collect();
                parsed
                    .map(|p| (recipe, p))
                    .ok_or_else(|| ClientError::Refused(format!("input types {types:?}")))
            }
            other => Err(ClientError::Refused(format!("inputs refused: {other:?}"))),
        }
    }

    /// Writes an input recipe's values.
    pub fn send_inputs(&mut self, recipe: u8, values: &[Value]) -> Result<(), ClientError> {
        let mut payload = Vec::new();
        for v in values {
            v.encode(&mut payload);
        }
        self.send(&Package::Data { recipe, payload })
    }

    /// Starts streaming.
    pub fn start(&mut self) -> Result<(), ClientError> {
        self.send(&Package::Start)?;
        match self.recv_raw()? {
            r if r.len() == 4 && rtde::decode(&r, false)? == Package::StartReply(true) => Ok(()),
            r => Err(ClientError::Refused(format!("S answered with {r:?}"))),
        }
    }

    /// The next output data package's values.
    pub fn receive(&mut self) -> Result<Vec<Value>, ClientError> {
        loop {
            if let Package::Data { payload, .. } = rtde::decode(&self.recv_raw()?, false)? {
                return Ok(rtde::decode_fields(&self.output_types, &payload)?);
            }
        }
    }
}

/// Whether a socket call that failed with `e` only has to be tried again: nothing was ready
/// within its time-out, or a signal interrupted it (on Linux a socket call with a time-out
/// fails so after the process was stopped and continued, even without a handler).
pub(crate) fn retry(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}

/// An I/O error's text, with "timed out" for the time-outs a blocking socket reports as
/// `WouldBlock` ("Resource temporarily unavailable (os error 11)" on Linux).
pub(crate) fn io_text(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => "timed out".into(),
        _ => e.to_string(),
    }
}
