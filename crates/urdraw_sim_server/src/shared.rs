//! What every thread of the virtual controller shares: the configuration, the controller
//! state, the message log, the running program and the control loop's hand-offs.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::clock::Clock;
use crate::controller::ControllerState;
use crate::controller::contact::World;

/// How the server runs.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// Address to bind (127.0.0.1 unless the user asks otherwise).
    pub host: IpAddr,
    /// CB3 timing: 125 Hz control rate (otherwise e-Series, 500 Hz).
    pub cb3: bool,
    /// The ports.
    pub ports: Ports,
    /// The surface the pen meets, if the server models one.
    pub world: Option<World>,
}

/// Where each interface listens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ports {
    /// Dashboard (29999).
    pub dashboard: u16,
    /// Primary (30001).
    pub primary: u16,
    /// Secondary (30002).
    pub secondary: u16,
    /// Realtime (30003).
    pub realtime: u16,
    /// RTDE (30004).
    pub rtde: u16,
}

impl Default for Ports {
    /// UR's ports.
    fn default() -> Self {
        Self {
            dashboard: 29999,
            primary: 30001,
            secondary: 30002,
            realtime: 30003,
            rtde: 30004,
        }
    }
}

impl Ports {
    /// Ports of the operating system's choosing (0 for each; [`SimServer::addresses`](crate::server::SimServer::addresses) says
    /// which it chose). For tests and for several servers on one address; UR's own clients
    /// expect [`Ports::default`].
    pub fn any() -> Self {
        Self {
            dashboard: 0,
            primary: 0,
            secondary: 0,
            realtime: 0,
            rtde: 0,
        }
    }
}

impl Default for ServerConfig {
    /// 127.0.0.1, e-Series timing, UR's ports, no surface.
    fn default() -> Self {
        Self {
            host: IpAddr::V4(std::net::Ipv4Addr::LOCALHOST),
            cb3: false,
            ports: Ports::default(),
            world: None,
        }
    }
}

impl ServerConfig {
    /// The control period, s.
    pub fn period_secs(&self) -> f64 {
        if self.cb3 { 1.0 / 125.0 } else { 1.0 / 500.0 }
    }
}

/// What every thread of the server shares.
pub(crate) struct Shared {
    /// The controller state.
    pub(crate) state: Mutex<ControllerState>,
    /// Messages for every primary/secondary client (KEY, text, runtime exceptions), in order.
    pub(crate) messages: Mutex<Vec<Vec<u8>>>,
    /// The running `def` program: its stop flag and thread.
    pub(crate) program: Mutex<Option<(Arc<AtomicBool>, JoinHandle<()>)>>,
    pub(crate) stop: AtomicBool,
    pub(crate) config: ServerConfig,
    /// The control loop's program hand-offs and published states.
    pub(crate) clock: Clock,
    /// Input variables owned by a connection (`IN_USE` for the others).
    pub(crate) input_owners: Mutex<HashMap<String, u64>>,
    /// The next connection's id.
    pub(crate) next_connection: AtomicU64,
    /// The trajectory handed over last ([`crate::server::SimServer::follow_trajectory`]),
    /// which the program [`crate::trajectory::PROGRAM`] follows.
    pub(crate) following: Mutex<Option<Arc<crate::trajectory::Following>>>,
    /// Held while a trajectory is handed over: one at a time.
    pub(crate) handover: Mutex<()>,
}
