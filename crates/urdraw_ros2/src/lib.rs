//! urdraw on a ROS 2 graph, without a ROS installation: the messages it publishes
//! ([`msg`], serde types in their CDR layout) and, with the feature `dds`, the node that
//! publishes them over RustDDS (`ros2-client`), and the virtual controller's
//! `FollowJointTrajectory` action server ([`action`]).

#[cfg(feature = "dds")]
pub mod action;
pub mod msg;
#[cfg(feature = "dds")]
pub mod node;

pub use msg::RosMessage;
