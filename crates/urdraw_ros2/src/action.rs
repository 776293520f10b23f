//! The virtual controller's `FollowJointTrajectory` action server, as UR's driver serves it:
//! `scaled_joint_trajectory_controller/follow_joint_trajectory` under the node's namespace
//! (`control_msgs/action/FollowJointTrajectory`), its three services and two topics.
//!
//! This module keeps the action's protocol: the goals' states (accepted, executing,
//! canceling, and how each ended), the answers to `send_goal`, `cancel_goal` and
//! `get_result` (a result asked for before its goal ends is answered when it does), and the
//! `status` and `feedback` topics. What a goal does is the caller's: [`TrajectoryAction::poll`]
//! hands it the new goals and the cancels, and it says back when a goal executes, how it goes
//! and how it ended.
//!
//! # Services on DDS
//!
//! A ROS 2 service is two DDS topics, `rq/<name>Request` and `rr/<name>Reply`. How a reply
//! names its request depends on the client's `rmw`, and the server answers the way
//! `RMW_IMPLEMENTATION` names, as every node of a graph is started with the same one:
//! - `rmw_cyclonedds_cpp` ([`Mapping::Cyclone`]): 16 bytes before the request (the
//!   client's id, a sequence number), which the reply repeats before its own body;
//! - anything else or unset, `rmw_fastrtps_cpp` being Humble's default
//!   ([`Mapping::FastDds`]): the request's sample identity (its inline QoS's related sample
//!   identity where it has one, as Fast DDS sends it), which the reply carries as its related
//!   sample identity.
//!
//! The services and topics are written here on RustDDS itself: `ros2-client` 0.8's Cyclone
//! mapping reads a request's body from its header's bytes (`Bytes::split_off` keeps the
//! head), so no Cyclone client's request could be read.
//!
//! # Bounds
//!
//! At most [`KEPT_GOALS`] goals are kept (the active ones and the newest that ended: their
//! results can still be asked for), at most [`PENDING_RESULTS`] result requests wait for
//! their goal, and each poll takes at most [`REQUESTS_PER_POLL`] requests of each service.

use std::collections::VecDeque;

use rustdds::policy::{Durability, History, Reliability};
use rustdds::rpc::SampleIdentity;
use rustdds::{DomainParticipant, QosPolicies, TopicKind};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::RosMessage;
use crate::msg::{
    CancelGoalRequest, CancelGoalResponse, FollowJointTrajectoryFeedback,
    FollowJointTrajectoryFeedbackMessage, FollowJointTrajectoryGetResultRequest,
    FollowJointTrajectoryGetResultResponse, FollowJointTrajectoryGoal, FollowJointTrajectoryResult,
    FollowJointTrajectorySendGoalRequest, FollowJointTrajectorySendGoalResponse, GoalInfo,
    GoalStatus, GoalStatusArray, Time, Uuid,
};

/// The action's name under the node's namespace, as UR's driver names it.
pub const ACTION_NAME: &str = "scaled_joint_trajectory_controller/follow_joint_trajectory";
/// How many goals are kept, the active ones and the newest that ended.
pub const KEPT_GOALS: usize = 32;
/// How many `get_result` requests may wait for their goal to end.
pub const PENDING_RESULTS: usize = 64;
/// How many requests of each service one poll takes.
pub const REQUESTS_PER_POLL: usize = 16;

/// A goal, as the caller knows it: its id's 16 bytes.
pub type GoalKey = [u8; 16];

/// How a service's reply names its request ([module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mapping {
    /// `rmw_cyclonedds_cpp`'s: a header in the data.
    Cyclone,
    /// `rmw_fastrtps_cpp`'s: the sample identity, in inline QoS.
    FastDds,
}

impl Mapping {
    /// The one `RMW_IMPLEMENTATION` names.
    pub fn from_env() -> Mapping {
        match std::env::var("RMW_IMPLEMENTATION") {
            Ok(rmw) if rmw.trim() == "rmw_cyclonedds_cpp" => Mapping::Cyclone,
            _ => Mapping::FastDds,
        }
    }
}

/// What a poll found for the caller to do.
#[derive(Clone, Debug)]
pub enum ActionEvent {
    /// A new goal, accepted: start it (and say [`TrajectoryAction::executing`]) or end it.
    Goal {
        /// Its id.
        id: GoalKey,
        /// What it asks.
        goal: Box<FollowJointTrajectoryGoal>,
    },
    /// A client asked to cancel this goal: stop it, then end it as canceled.
    Cancel {
        /// Its id.
        id: GoalKey,
    },
}

/// How a goal ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalEnd {
    /// `SUCCEEDED`.
    Succeeded,
    /// `CANCELED`.
    Canceled,
    /// `ABORTED`.
    Aborted,
}

/// `rmw_cyclonedds_cpp`'s request header and the message after it.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct WithHeader<T> {
    client: u64,
    sequence: i64,
    body: T,
}

/// Who asked: what the reply must carry.
#[derive(Clone, Copy, Debug)]
enum Asker {
    Cyclone { client: u64, sequence: i64 },
    FastDds(SampleIdentity),
}

type Reader<T> = rustdds::no_key::DataReaderCdr<T>;
type Writer<T> = rustdds::no_key::DataWriterCdr<T>;

/// One service's two topics.
enum Service<Q: DeserializeOwned + 'static, A: Serialize + 'static> {
    Cyclone {
        requests: Reader<WithHeader<Q>>,
        replies: Writer<WithHeader<A>>,
    },
    FastDds {
        requests: Reader<Q>,
        replies: Writer<A>,
    },
}

impl<Q: RosMessage + DeserializeOwned + 'static, A: RosMessage + Serialize + 'static>
    Service<Q, A>
{
    fn new(
        participant: &DomainParticipant,
        ends: &Ends,
        mapping: Mapping,
        name: &str,
    ) -> Result<Self, String> {
        let topic = |prefix: &str, suffix: &str, kind: String| {
            participant
                .create_topic(
                    format!("{prefix}{}/{name}{suffix}", ends.base),
                    kind,
                    &ends.services,
                    TopicKind::NoKey,
                )
                .map_err(|e| format!("{e:?}"))
        };
        let q = topic("rq", "Request", Q::dds_type_name())?;
        let a = topic("rr", "Reply", A::dds_type_name())?;
        Ok(match mapping {
            Mapping::Cyclone => {
                let (requests, replies) = ends.endpoints(&q, &a)?;
                Service::Cyclone { requests, replies }
            }
            Mapping::FastDds => {
                let (requests, replies) = ends.endpoints(&q, &a)?;
                Service::FastDds { requests, replies }
            }
        })
    }

    /// The next request: `Ok(None)` when there is none, `Err` for one that could not be read.
    fn take(&mut self) -> Result<Option<(Asker, Q)>, ()> {
        match self {
            Service::Cyclone { requests, .. } => match requests.take_next_sample() {
                Ok(Some(s)) => {
                    let r = s.into_value();
                    Ok(Some((
                        Asker::Cyclone {
                            client: r.client,
                            sequence: r.sequence,
                        },
                        r.body,
                    )))
                }
                Ok(None) => Ok(None),
                Err(_) => Err(()),
            },
            Service::FastDds { requests, .. } => match requests.take_next_sample() {
                Ok(Some(s)) => {
                    let info = s.sample_info();
                    // Fast DDS names the request in its related sample identity, sometimes
                    // without a sequence number (then the sample's own).
                    let own = info.sample_identity();
                    let mut id = info.related_sample_identity().unwrap_or(own);
                    if id.sequence_number == rustdds::SequenceNumber::UNKNOWN {
                        id.sequence_number = own.sequence_number;
                    }
                    Ok(Some((Asker::FastDds(id), s.into_value())))
                }
                Ok(None) => Ok(None),
                Err(_) => Err(()),
            },
        }
    }

    /// Replies to `asker`: whether it was written.
    fn reply(&self, asker: Asker, body: A) -> bool {
        match (self, asker) {
            (Service::Cyclone { replies, .. }, Asker::Cyclone { client, sequence }) => replies
                .write(
                    WithHeader {
                        client,
                        sequence,
                        body,
                    },
                    None,
                )
                .is_ok(),
            (Service::FastDds { replies, .. }, Asker::FastDds(id)) => replies
                .write_with_options(
                    body,
                    rustdds::WriteOptionsBuilder::new()
                        .related_sample_identity(id)
                        .build(),
                )
                .is_ok(),
            _ => false,
        }
    }
}

/// What the services and topics are made with.
struct Ends {
    /// `rt`-less: `/arm1/scaled_joint_trajectory_controller/follow_joint_trajectory/_action`.
    base: String,
    services: QosPolicies,
    publisher: rustdds::Publisher,
    subscriber: rustdds::Subscriber,
}

impl Ends {
    /// A reader of `requests` and a writer of `replies`.
    fn endpoints<Q: DeserializeOwned + 'static, A: Serialize + 'static>(
        &self,
        requests: &rustdds::Topic,
        replies: &rustdds::Topic,
    ) -> Result<(Reader<Q>, Writer<A>), String> {
        let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
        Ok((
            self.subscriber
                .create_datareader_no_key_cdr(requests, None)
                .map_err(|x| e(&x))?,
            self.publisher
                .create_datawriter_no_key_cdr(replies, None)
                .map_err(|x| e(&x))?,
        ))
    }
}

struct Goal {
    id: Uuid,
    accepted: Time,
    status: i8,
    result: Option<FollowJointTrajectoryResult>,
}

/// The action server and its goals.
pub struct TrajectoryAction {
    send_goal: Service<FollowJointTrajectorySendGoalRequest, FollowJointTrajectorySendGoalResponse>,
    cancel_goal: Service<CancelGoalRequest, CancelGoalResponse>,
    get_result:
        Service<FollowJointTrajectoryGetResultRequest, FollowJointTrajectoryGetResultResponse>,
    feedback: Writer<FollowJointTrajectoryFeedbackMessage>,
    status: Writer<GoalStatusArray>,
    goals: VecDeque<Goal>,
    pending_results: VecDeque<(Asker, Uuid)>,
    /// Requests that could not be read or answered, and messages not written.
    pub failed: usize,
}

/// Reliable (a write never blocks), transient local when `latched`, keep last `depth`.
pub(crate) fn qos(latched: bool, depth: i32) -> QosPolicies {
    rustdds::QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(0),
        })
        .durability(if latched {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(History::KeepLast { depth })
        .build()
}

fn now() -> Time {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    Time::from_secs(secs)
}

impl TrajectoryAction {
    /// The action server on `participant`, under `namespace` (`""`: the root; checked as a
    /// ROS 2 name by the node), answering the way `mapping` says.
    pub fn start(
        participant: &DomainParticipant,
        namespace: &str,
        mapping: Mapping,
    ) -> Result<TrajectoryAction, String> {
        let space = namespace.trim_matches('/');
        let base = if space.is_empty() {
            format!("/{ACTION_NAME}/_action")
        } else {
            format!("/{space}/{ACTION_NAME}/_action")
        };
        let e = |e: &dyn std::fmt::Debug| format!("{e:?}");
        let ends = Ends {
            base,
            services: qos(false, 10),
            publisher: participant
                .create_publisher(&QosPolicies::qos_none())
                .map_err(|x| e(&x))?,
            subscriber: participant
                .create_subscriber(&QosPolicies::qos_none())
                .map_err(|x| e(&x))?,
        };
        let topic = |name: &str, kind: String, qos: &QosPolicies| {
            participant
                .create_topic(
                    format!("rt{}/{name}", ends.base),
                    kind,
                    qos,
                    TopicKind::NoKey,
                )
                .map_err(|x| e(&x))
        };
        let feedback = topic(
            "feedback",
            FollowJointTrajectoryFeedbackMessage::dds_type_name(),
            &ends.services,
        )?;
        let status = topic("status", GoalStatusArray::dds_type_name(), &qos(true, 1))?;
        Ok(TrajectoryAction {
            send_goal: Service::new(participant, &ends, mapping, "send_goal")?,
            cancel_goal: Service::new(participant, &ends, mapping, "cancel_goal")?,
            get_result: Service::new(participant, &ends, mapping, "get_result")?,
            feedback: ends
                .publisher
                .create_datawriter_no_key_cdr(&feedback, None)
                .map_err(|x| e(&x))?,
            status: ends
                .publisher
                .create_datawriter_no_key_cdr(&status, None)
                .map_err(|x| e(&x))?,
            goals: VecDeque::new(),
            pending_results: VecDeque::new(),
            failed: 0,
        })
    }

    fn find(&mut self, id: &GoalKey) -> Option<&mut Goal> {
        self.goals.iter_mut().find(|g| g.id.uuid == *id)
    }

    fn count(&mut self, ok: bool) {
        if !ok {
            self.failed += 1;
        }
    }

    fn publish_statuses(&mut self) {
        let status_list = self
            .goals
            .iter()
            .map(|g| GoalStatus {
                goal_info: GoalInfo {
                    goal_id: g.id,
                    stamp: g.accepted,
                },
                status: g.status,
            })
            .collect();
        let ok = self
            .status
            .write(GoalStatusArray { status_list }, None)
            .is_ok();
        self.count(ok);
    }

    /// Answers the requests that came: new goals (accepted, and handed on), cancels (the
    /// goals they name that have not ended are canceling, and handed on), results (answered
    /// now for a goal that ended or is unknown, later for one that goes on).
    pub fn poll(&mut self) -> Vec<ActionEvent> {
        let mut events = Vec::new();
        let mut changed = false;
        for _ in 0..REQUESTS_PER_POLL {
            let (asker, request) = match self.send_goal.take() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(()) => {
                    self.failed += 1;
                    continue;
                }
            };
            let stamp = now();
            // Room for it: the oldest goals that ended go first.
            while self.goals.len() >= KEPT_GOALS {
                match self.goals.iter().position(|g| g.result.is_some()) {
                    Some(i) => {
                        self.goals.remove(i);
                    }
                    None => break,
                }
            }
            let known = self.goals.iter().any(|g| g.id == request.goal_id);
            let accepted = self.goals.len() < KEPT_GOALS && !known;
            let ok = self.send_goal.reply(
                asker,
                FollowJointTrajectorySendGoalResponse { accepted, stamp },
            );
            self.count(ok);
            if accepted {
                self.goals.push_back(Goal {
                    id: request.goal_id,
                    accepted: stamp,
                    status: GoalStatus::ACCEPTED,
                    result: None,
                });
                changed = true;
                events.push(ActionEvent::Goal {
                    id: request.goal_id.uuid,
                    goal: Box::new(request.goal),
                });
            }
        }
        for _ in 0..REQUESTS_PER_POLL {
            let (asker, request) = match self.cancel_goal.take() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(()) => {
                    self.failed += 1;
                    continue;
                }
            };
            let response = self.cancel(&request.goal_info, &mut events);
            changed |= !response.goals_canceling.is_empty();
            let ok = self.cancel_goal.reply(asker, response);
            self.count(ok);
        }
        for _ in 0..REQUESTS_PER_POLL {
            let (asker, request) = match self.get_result.take() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(()) => {
                    self.failed += 1;
                    continue;
                }
            };
            let goal = self.goals.iter().find(|g| g.id == request.goal_id);
            match goal.map(|g| (g.status, g.result.clone())) {
                Some((status, Some(result))) => {
                    let ok = self.get_result.reply(
                        asker,
                        FollowJointTrajectoryGetResultResponse { status, result },
                    );
                    self.count(ok);
                }
                Some((_, None)) => {
                    if self.pending_results.len() >= PENDING_RESULTS {
                        self.pending_results.pop_front();
                        self.failed += 1;
                    }
                    self.pending_results.push_back((asker, request.goal_id));
                }
                None => {
                    let ok = self.get_result.reply(
                        asker,
                        FollowJointTrajectoryGetResultResponse {
                            status: GoalStatus::UNKNOWN,
                            result: FollowJointTrajectoryResult::default(),
                        },
                    );
                    self.count(ok);
                }
            }
        }
        if changed {
            self.publish_statuses();
        }
        events
    }

    /// `action_msgs/srv/CancelGoal`, as `rcl_action_process_cancel_request` answers it:
    /// - an id and no stamp: that goal — `ERROR_UNKNOWN_GOAL_ID` if there is none,
    ///   `ERROR_GOAL_TERMINATED` if it cannot be cancelled (it ended, or is canceling);
    /// - a zero id and no stamp: every goal; a zero id and a stamp: every goal accepted at or
    ///   before it; an id and a stamp: that goal and those — `ERROR_NONE`, with the goals
    ///   that are now canceling (none, maybe).
    ///
    /// A goal accepted or executing can be cancelled.
    fn cancel(&mut self, info: &GoalInfo, events: &mut Vec<ActionEvent>) -> CancelGoalResponse {
        let all = info.goal_id == Uuid::default();
        let by_time = info.stamp != Time::default();
        let before = |t: &Time| (t.sec, t.nanosec) <= (info.stamp.sec, info.stamp.nanosec);
        let cancelable =
            |status: i8| matches!(status, GoalStatus::ACCEPTED | GoalStatus::EXECUTING);
        let mut goals_canceling = Vec::new();
        let mut named = None;
        for g in &mut self.goals {
            let this = !all && g.id == info.goal_id;
            if this {
                named = Some(cancelable(g.status));
            }
            let chosen = this || (all && !by_time) || (by_time && before(&g.accepted));
            if chosen && cancelable(g.status) {
                events.push(ActionEvent::Cancel { id: g.id.uuid });
                g.status = GoalStatus::CANCELING;
                goals_canceling.push(GoalInfo {
                    goal_id: g.id,
                    stamp: g.accepted,
                });
            }
        }
        let return_code = match (all, by_time, named) {
            (false, false, None) => CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID,
            (false, false, Some(false)) => CancelGoalResponse::ERROR_GOAL_TERMINATED,
            _ => CancelGoalResponse::ERROR_NONE,
        };
        CancelGoalResponse {
            return_code,
            goals_canceling,
        }
    }

    /// The goal is executing.
    pub fn executing(&mut self, id: &GoalKey) {
        if let Some(g) = self.find(id).filter(|g| g.status == GoalStatus::ACCEPTED) {
            g.status = GoalStatus::EXECUTING;
            self.publish_statuses();
        }
    }

    /// Publishes the goal's feedback.
    pub fn feedback(&mut self, id: &GoalKey, feedback: FollowJointTrajectoryFeedback) {
        let Some(goal_id) = self.find(id).map(|g| g.id) else {
            return;
        };
        let message = FollowJointTrajectoryFeedbackMessage { goal_id, feedback };
        let ok = self.feedback.write(message, None).is_ok();
        self.count(ok);
    }

    /// The goal ended: its status and result, sent to whoever asked for it.
    pub fn finish(&mut self, id: &GoalKey, end: GoalEnd, result: FollowJointTrajectoryResult) {
        let status = match end {
            GoalEnd::Succeeded => GoalStatus::SUCCEEDED,
            GoalEnd::Canceled => GoalStatus::CANCELED,
            GoalEnd::Aborted => GoalStatus::ABORTED,
        };
        let Some(g) = self.find(id).filter(|g| g.result.is_none()) else {
            return;
        };
        g.status = status;
        g.result = Some(result.clone());
        let goal_id = g.id;
        let (waiting, others): (Vec<_>, Vec<_>) = self
            .pending_results
            .drain(..)
            .partition(|(_, asked)| *asked == goal_id);
        self.pending_results = others.into();
        for (asker, _) in waiting {
            let ok = self.get_result.reply(
                asker,
                FollowJointTrajectoryGetResultResponse {
                    status,
                    result: result.clone(),
                },
            );
            self.count(ok);
        }
        self.publish_statuses();
    }
}
