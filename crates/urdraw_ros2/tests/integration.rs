//! urdraw_ros2's tests (one binary).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod message_layouts;
