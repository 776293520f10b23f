//! A ROS 2 node over RustDDS (`ros2-client`, no ROS installation): urdraw's topics with the
//! names and types UR's ROS 2 driver uses where it has one.
//!
//! | topic | type | QoS |
//! | --- | --- | --- |
//! | `joint_states` | `sensor_msgs/msg/JointState` | reliable, keep last 100 |
//! | `tf` | `tf2_msgs/msg/TFMessage` | reliable, keep last 100 |
//! | `tf_static` | `tf2_msgs/msg/TFMessage` | reliable, transient local, keep last 1 (latched) |
//! | `urdraw/plan` | `visualization_msgs/msg/Marker` | reliable, transient local, keep last 1 |
//! | `urdraw/ink` | `visualization_msgs/msg/Marker` | reliable, keep last 100 |
//! | `speed_scaling_state_broadcaster/speed_scaling` | `std_msgs/msg/Float64` (percent, as UR's broadcaster) | reliable, keep last 100 |
//!
//! A drawing ([`Role::Drawing`]) has all but the last; the virtual controller
//! ([`Role::Controller`]) has `joint_states`, `tf` and the last, as UR's driver does.
//!
//! The names are under the node's namespace (`--ros2-namespace arm1`: `/arm1/joint_states`,
//! DDS topic `rt/arm1/joint_states`). The domain is `ROS_DOMAIN_ID`'s
//! (0 without it). A message that cannot be written is counted, never waited for: a
//! drawing does not slow down for a reader.

use ros2_client::{Context, ContextOptions, Name, Node, NodeName, NodeOptions};
use rustdds::{DataWriterStatus, QosPolicies, StatusEvented, TopicKind};

use crate::action::qos;
use crate::msg::{Float64, JointState, Marker, RosMessage, TfMessage};

/// The node's name.
pub const NODE_NAME: &str = "urdraw";

/// Once some readers have matched, the wait for more ends when the set has not changed for
/// this long.
pub const READERS_SETTLED: std::time::Duration = std::time::Duration::from_secs(1);

/// A run waits this long for any reader to match before it takes it that nobody listens.
pub const ANY_READER_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

/// The most `ROS_DOMAIN_ID` may be (ROS 2's limit for the default port mapping).
pub const MAX_DOMAIN_ID: u16 = 232;

/// Why the node cannot start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Ros2Error {
    /// `ROS_DOMAIN_ID` is not a domain.
    #[error("ROS_DOMAIN_ID={0:?} is not a ROS 2 domain (0–232)")]
    Domain(String),
    /// The namespace is not a ROS 2 name.
    #[error("--ros2-namespace {namespace:?}: {reason}")]
    Namespace {
        /// As given.
        namespace: String,
        /// What is wrong with it.
        reason: String,
    },
    /// DDS could not start (no interface, no multicast, …).
    #[error("the ROS 2 node could not start: {0}")]
    Dds(String),
}

/// The domain `ROS_DOMAIN_ID` names (0 when it is unset or empty).
pub fn domain_from_env() -> Result<u16, Ros2Error> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= MAX_DOMAIN_ID)
            .ok_or(Ros2Error::Domain(v)),
    }
}

/// One topic's writer: RustDDS's own, for its matched readers.
type Writer<M> = rustdds::no_key::DataWriterCdr<M>;

/// What the node publishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A drawing: `joint_states`, `tf`, `tf_static`, `urdraw/plan`, `urdraw/ink`.
    Drawing,
    /// The virtual controller: `joint_states`, `tf`,
    /// `speed_scaling_state_broadcaster/speed_scaling`.
    Controller,
}

/// The writers a drawing has besides the state's.
struct DrawingWriters {
    tf_static: Writer<TfMessage>,
    plan: Writer<Marker>,
    ink: Writer<Marker>,
}

/// urdraw's ROS 2 node and its publishers.
pub struct Ros2Node {
    // The writers come first: fields drop in order, and a writer dropped after its
    // participant cannot say goodbye (RustDDS logs an error for each).
    joint_states: Writer<JointState>,
    tf: Writer<TfMessage>,
    drawing: Option<DrawingWriters>,
    speed_scaling: Option<Writer<Float64>>,
    /// Messages that could not be written.
    pub failed: usize,
    /// Each writer's matched readers, by its last status event ([`Ros2Node::matched`]'s
    /// order).
    matched: Vec<usize>,
    /// The namespace, as given.
    namespace: String,
    // Kept alive for as long as the writers are: the node is what `ros2 node list` shows.
    _node: Node,
    /// Its DDS participant.
    participant: rustdds::DomainParticipant,
    _context: Context,
}

impl Ros2Node {
    /// The node `urdraw` in `namespace` (`""`: the root) on `domain`, the topics of its
    /// `role` created.
    pub fn start(domain: u16, namespace: &str, role: Role) -> Result<Ros2Node, Ros2Error> {
        let dds = |e: &dyn std::fmt::Debug| Ros2Error::Dds(format!("{e:?}"));
        let space = namespace.trim_matches('/');
        let bad_namespace = |e: &dyn std::fmt::Debug| Ros2Error::Namespace {
            namespace: namespace.to_string(),
            reason: format!("{e:?}"),
        };
        let name = NodeName::new(&format!("/{space}"), NODE_NAME).map_err(|e| bad_namespace(&e))?;
        let context =
            Context::with_options(ContextOptions::new().domain_id(domain)).map_err(|e| dds(&e))?;
        let node = context
            .new_node(name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| dds(&e))?;
        let participant = context.domain_participant();
        let publisher = participant
            .create_publisher(&QosPolicies::qos_none())
            .map_err(|e| dds(&e))?;
        // DDS names as ROS 2 writes them: `rt/arm1/urdraw/plan` for `urdraw/plan` in `arm1`
        // (the name checked as a ROS 2 name first).
        let topic = |topic: &str, kind: String, qos: &QosPolicies| {
            let (dir, base) = topic.rsplit_once('/').unwrap_or(("", topic));
            let path: Vec<&str> = [space, dir].into_iter().filter(|p| !p.is_empty()).collect();
            let path = format!("/{}", path.join("/"));
            Name::new(&path, base).map_err(|e| bad_namespace(&e))?;
            let dds_name = format!("rt{}/{base}", path.trim_end_matches('/'));
            participant
                .create_topic(dds_name, kind, qos, TopicKind::NoKey)
                .map_err(|e| dds(&e))
        };
        let volatile = qos(false, 100);
        let latched = qos(true, 1);
        macro_rules! writer {
            ($name:expr, $type:ty, $qos:expr) => {{
                let t = topic($name, <$type>::dds_type_name(), $qos)?;
                publisher
                    .create_datawriter_no_key_cdr::<$type>(&t, None)
                    .map_err(|e| dds(&e))?
            }};
        }
        let drawing = match role {
            Role::Drawing => Some(DrawingWriters {
                tf_static: writer!("tf_static", TfMessage, &latched),
                plan: writer!("urdraw/plan", Marker, &latched),
                ink: writer!("urdraw/ink", Marker, &volatile),
            }),
            Role::Controller => None,
        };
        let speed_scaling = match role {
            Role::Controller => Some(writer!(
                "speed_scaling_state_broadcaster/speed_scaling",
                Float64,
                &volatile
            )),
            Role::Drawing => None,
        };
        Ok(Ros2Node {
            joint_states: writer!("joint_states", JointState, &volatile),
            tf: writer!("tf", TfMessage, &volatile),
            drawing,
            speed_scaling,
            _node: node,
            participant: participant.clone(),
            namespace: namespace.to_string(),
            _context: context,
            failed: 0,
            matched: Vec::new(),
        })
    }

    /// The virtual controller's `FollowJointTrajectory` action server on this node
    /// ([`crate::action`]).
    pub fn trajectory_action(&mut self) -> Result<crate::action::TrajectoryAction, Ros2Error> {
        crate::action::TrajectoryAction::start(
            &self.participant,
            &self.namespace,
            crate::action::Mapping::from_env(),
        )
        .map_err(Ros2Error::Dds)
    }

    /// How many readers each topic of the node's role has matched: `joint_states`, `tf`,
    /// then `tf_static`, `urdraw/plan`, `urdraw/ink` for a drawing or `speed_scaling` for
    /// the controller (from the writers' status events).
    pub fn matched(&mut self) -> Vec<usize> {
        fn update<M: serde::Serialize>(writer: &Writer<M>, count: &mut usize) {
            while let Some(status) = writer.try_recv_status() {
                if let DataWriterStatus::PublicationMatched { current, .. } = status {
                    *count = usize::try_from(current.count()).unwrap_or(0);
                }
            }
        }
        let topics = 2
            + if self.drawing.is_some() { 3 } else { 0 }
            + usize::from(self.speed_scaling.is_some());
        let m = &mut self.matched;
        m.resize(topics, 0);
        update(&self.joint_states, &mut m[0]);
        update(&self.tf, &mut m[1]);
        if let Some(d) = &self.drawing {
            update(&d.tf_static, &mut m[2]);
            update(&d.plan, &mut m[3]);
            update(&d.ink, &mut m[4]);
        }
        if let Some(w) = &self.speed_scaling {
            update(w, &mut m[2]);
        }
        m.clone()
    }

    /// Waits, at most `limit` and while `cancelled` says no, for the readers there are to
    /// be ready. DDS discovery takes a few seconds, and a reader drops what a writer it has
    /// not discovered yet sends. This writer matches a remote reader within a fraction of a
    /// second, well before that reader has discovered the writer (3–7 s with Cyclone DDS,
    /// measured), and only an acknowledgment says it has. So:
    /// - no reader at all within [`ANY_READER_WAIT`] (or `limit`): nobody listens, go;
    /// - otherwise until every topic has a reader, or the readers matched have not changed
    ///   for [`READERS_SETTLED`] (a reader of some topics only);
    /// - then until the readers of `joint_states`, `tf` and `tf_static` have acknowledged
    ///   what was written (write the robot's state as it stands, and the static transforms,
    ///   first; a topic without a reader has nothing to wait for).
    ///
    /// Returns the readers matched ([`Ros2Node::matched`]) and whether all was acknowledged.
    pub fn wait_for_readers(
        &mut self,
        limit: std::time::Duration,
        cancelled: &dyn Fn() -> bool,
    ) -> (Vec<usize>, bool) {
        let start = std::time::Instant::now();
        let tick = std::time::Duration::from_millis(20);
        let over = |start: std::time::Instant| start.elapsed() >= limit || cancelled();
        while self.matched().iter().all(|m| *m == 0) {
            if start.elapsed() >= limit.min(ANY_READER_WAIT) || cancelled() {
                return (self.matched(), false);
            }
            std::thread::sleep(tick);
        }
        let mut seen = self.matched();
        let mut since = std::time::Instant::now();
        while seen.contains(&0) && since.elapsed() < READERS_SETTLED && !over(start) {
            std::thread::sleep(tick);
            let now = self.matched();
            if now != seen {
                seen = now;
                since = std::time::Instant::now();
            }
        }
        // Acknowledgments, a slice at a time so that a cancel is seen.
        let mut acknowledged = false;
        while !acknowledged && !over(start) {
            let slice = std::time::Duration::from_millis(100);
            let acked = |w: Result<bool, _>| w.unwrap_or(false);
            acknowledged = acked(self.joint_states.wait_for_acknowledgments(slice))
                && acked(self.tf.wait_for_acknowledgments(slice))
                && self
                    .drawing
                    .as_ref()
                    .is_none_or(|d| acked(d.tf_static.wait_for_acknowledgments(slice)));
        }
        (self.matched(), acknowledged)
    }

    /// Counts a message that could not be written.
    fn sent(&mut self, ok: bool) {
        if !ok {
            self.failed += 1;
        }
    }

    /// Publishes a joint state.
    pub fn joint_state(&mut self, m: JointState) {
        let ok = write(Some(&self.joint_states), m);
        self.sent(ok);
    }

    /// Publishes transforms on `tf`.
    pub fn tf(&mut self, m: TfMessage) {
        let ok = write(Some(&self.tf), m);
        self.sent(ok);
    }

    /// Publishes transforms on `tf_static` (latched: later subscribers get it too; a
    /// drawing's).
    pub fn tf_static(&mut self, m: TfMessage) {
        let ok = write(self.drawing.as_ref().map(|d| &d.tf_static), m);
        self.sent(ok);
    }

    /// Publishes the planned strokes (latched; a drawing's).
    pub fn plan(&mut self, m: Marker) {
        let ok = write(self.drawing.as_ref().map(|d| &d.plan), m);
        self.sent(ok);
    }

    /// Publishes ink (a drawing's).
    pub fn ink(&mut self, m: Marker) {
        let ok = write(self.drawing.as_ref().map(|d| &d.ink), m);
        self.sent(ok);
    }

    /// Publishes the speed scaling, percent (the controller's).
    pub fn speed_scaling(&mut self, percent: f64) {
        let ok = write(self.speed_scaling.as_ref(), Float64 { data: percent });
        self.sent(ok);
    }
}

/// Writes `m` with `writer` (none: this role has no such topic, nothing to write); whether
/// it was written.
fn write<M: serde::Serialize>(writer: Option<&Writer<M>>, m: M) -> bool {
    writer.is_none_or(|w| w.write(m, None).is_ok())
}
