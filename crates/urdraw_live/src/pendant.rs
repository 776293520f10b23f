//! The live view of a virtual controller, with a pendant (`urdraw sim-server --pendant`):
//! the arm as the controller moves it, jog by joint or along and about `base`'s axes (held
//! down: the page sends a heartbeat every 50 ms, and the controller stops the jog 200 ms after
//! the last — a dead-man), free-drive, the speed slider, power and brakes, the protective-stop
//! reset, and an emergency-stop button and its release.
//!
//! The page acts through `POST /pendant?action=…` (see [`Action::parse`]); what it acts on is
//! a [`Pendant`], which the CLI implements for its `SimServer`, so this crate knows no
//! controller.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use urdraw_control::{Event, EventSink};
use urdraw_kin::{DhModel, JointVector, Pose, Tcp, Tool0};
use urdraw_robot::{Board, RobotState};

use crate::Hub;

/// What the pendant's page can ask for.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Jog `axis` (`j1`…`j6`, `x`, `y`, `z`, `rx`, `ry`, `rz`) in `direction` (±1); sent again
    /// every 50 ms while held. `press` numbers the button press: a heartbeat that arrives
    /// after its press's release (requests travel on separate connections, and may overtake
    /// each other) must be ignored.
    Jog {
        /// The axis's name.
        axis: String,
        /// +1 or −1.
        direction: f64,
        /// Which press this heartbeat belongs to (increasing), if the page numbers them.
        press: Option<u64>,
    },
    /// The jog button let go (of press `press`, if numbered).
    Release {
        /// The press released.
        press: Option<u64>,
    },
    /// The emergency-stop button.
    EmergencyStop,
    /// Its release.
    ReleaseEmergencyStop,
    /// Power on.
    PowerOn,
    /// Power off.
    PowerOff,
    /// Release the brakes.
    BrakeRelease,
    /// Reset a protective stop.
    UnlockProtectiveStop,
    /// The speed slider, 0–1.
    SpeedSlider(f64),
    /// Free-drive on or off.
    FreeDrive(bool),
}

impl Action {
    /// The action of a query string: `action=jog&axis=j1&direction=1&press=7`, `action=estop`,
    /// `action=estop-release`, `action=power-on`, `action=power-off`, `action=brake-release`,
    /// `action=unlock-protective-stop`, `action=release&press=7`, `action=speed&fraction=0.5`,
    /// `action=freedrive&on=1`.
    pub fn parse(query: &str) -> Result<Action, String> {
        let get = |key: &str| {
            query
                .split('&')
                .find_map(|kv| kv.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
        };
        let number = |key: &str| -> Result<f64, String> {
            let text = get(key).ok_or_else(|| format!("`{key}` is missing"))?;
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{key}={text}` is not a number"))
        };
        let press = || -> Result<Option<u64>, String> {
            get("press")
                .map(|p| {
                    p.parse::<u64>()
                        .map_err(|_| format!("`press={p}` is not a count"))
                })
                .transpose()
        };
        Ok(match get("action").unwrap_or("") {
            "jog" => {
                let axis = get("axis").ok_or("`axis` is missing")?.to_string();
                let direction = number("direction")?;
                if direction.abs() != 1.0 {
                    return Err(format!("direction {direction} is not 1 or -1"));
                }
                Action::Jog {
                    axis,
                    direction,
                    press: press()?,
                }
            }
            "release" => Action::Release { press: press()? },
            "estop" => Action::EmergencyStop,
            "estop-release" => Action::ReleaseEmergencyStop,
            "power-on" => Action::PowerOn,
            "power-off" => Action::PowerOff,
            "brake-release" => Action::BrakeRelease,
            "unlock-protective-stop" => Action::UnlockProtectiveStop,
            "speed" => {
                let f = number("fraction")?;
                if !(0.0..=1.0).contains(&f) {
                    return Err(format!("fraction {f} is outside 0–1"));
                }
                Action::SpeedSlider(f)
            }
            "freedrive" => Action::FreeDrive(number("on")? != 0.0),
            other => return Err(format!("`{other}` is not a pendant action")),
        })
    }
}

/// A controller the pendant drives.
pub trait Pendant: Send + Sync {
    /// The controller's clock (s) and the arm's joints (rad) now.
    fn joints(&self) -> (f64, JointVector);
    /// What the pendant shows (robot mode, safety mode, program, speed slider, free-drive),
    /// as a JSON object.
    fn status(&self) -> serde_json::Value;
    /// Carries out `action`: a one-line reply, or why it was refused.
    fn act(&self, action: &Action) -> Result<String, String>;
}

/// The pendant's loop: the arm's state as frames to the pages (60 a second) and the
/// controller's status when it changes; ends when `stop` is set.
pub fn watch(
    hub: &Arc<Hub>,
    pendant: Arc<dyn Pendant>,
    model: &DhModel,
    tool0_from_tcp: &Pose<Tool0, Tcp>,
    board: &Board,
    stop: Arc<AtomicBool>,
) -> JoinHandle<()> {
    hub.set_pendant(Arc::clone(&pendant));
    let mut sink = hub.sink("pendant", model, tool0_from_tcp, board);
    let hub = Arc::clone(hub);
    std::thread::spawn(move || {
        let mut last_status = String::new();
        let mut polls = 0u64;
        while !stop.load(Ordering::SeqCst) {
            let (t_secs, q) = pendant.joints();
            sink.event(&Event::State(&RobotState {
                t_secs,
                q,
                contact_force_n: None,
            }));
            polls += 1;
            if polls.is_multiple_of(6) {
                let status = pendant.status().to_string();
                if status != last_status {
                    hub.set_status(&status);
                    last_status = status;
                }
            }
            std::thread::sleep(Duration::from_millis(8));
        }
    })
}
