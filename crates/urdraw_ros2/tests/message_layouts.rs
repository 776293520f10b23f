//! Each message's DDS type name and CDR bytes equal those of the same message written from
//! its ROS 2 `.msg` definition as a Cyclone DDS IDL type and serialized by Cyclone DDS
//! (`ros2_layouts.py`, PyPI `cyclonedds`): an encoder other than ours, and the one
//! `rmw_cyclonedds` uses.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use byteorder::LittleEndian;
use serde::Serialize;
use serde_json::{Value, json};
use urdraw_ros2::RosMessage;
use urdraw_ros2::msg::*;

fn python() -> PathBuf {
    let venv = std::env::var("URDRAW_UR_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    assert!(
        venv.exists(),
        "{} is missing: ./scripts/test creates the venv with cyclonedds==11.0.1",
        venv.display()
    );
    venv
}

/// One message: its DDS type name, its value as JSON, its CDR bytes by cdr-encoding (what
/// RustDDS writes), hex.
fn case<M: RosMessage + Serialize>(message: &M) -> (String, Value, String) {
    let bytes = cdr_encoding::to_vec::<M, LittleEndian>(message).unwrap();
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    (
        M::dds_type_name(),
        serde_json::to_value(message).unwrap(),
        hex,
    )
}

fn header(frame: &str) -> Header {
    Header {
        stamp: Time::from_secs(1_766_563_200.123_456),
        frame_id: frame.into(),
    }
}

fn colour(r: f32) -> ColorRgba {
    ColorRgba {
        r,
        g: 0.25,
        b: 0.5,
        a: 1.0,
    }
}

#[test]
fn every_message_is_laid_out_as_cyclone_dds_lays_out_its_ros_2_definition() {
    let point = |x: f64| Point {
        x,
        y: -0.25,
        z: 1e-9,
    };
    let transform = |child: &str| TransformStamped {
        header: header("base_link"),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: 0.1,
                y: -0.2,
                z: 0.3,
            },
            rotation: Quaternion {
                x: 0.5,
                y: -0.5,
                z: 0.5,
                w: 0.5,
            },
        },
    };
    let cases = [
        case(&Time::from_secs(-1.5)),
        case(&Float64 { data: -0.1 }),
        case(&JointState {
            header: header("base_link"),
            name: vec!["shoulder_pan_joint".into(), "elbow_joint".into()],
            position: vec![0.1, -1.2],
            velocity: vec![0.01, 0.0],
            effort: Vec::new(),
        }),
        // A string whose length makes the next double need padding, and none.
        case(&JointState {
            header: header("b"),
            name: vec!["abc".into()],
            position: vec![std::f64::consts::PI],
            velocity: Vec::new(),
            effort: vec![1.0],
        }),
        case(&TfMessage {
            transforms: vec![transform("tool0"), transform("pen_tip")],
        }),
        case(&TfMessage::default()),
        case(&Marker {
            header: header("board"),
            ns: "urdraw/ink".into(),
            id: 7,
            kind: Marker::LINE_LIST,
            action: Marker::ADD,
            pose: Pose::default(),
            scale: Vector3 {
                x: 0.0005,
                y: 0.0,
                z: 0.0,
            },
            color: colour(0.1),
            lifetime: Duration::default(),
            frame_locked: true,
            points: vec![point(0.0), point(0.01), point(0.02)],
            colors: vec![colour(0.9)],
            texture_resource: String::new(),
            texture: CompressedImage {
                header: header("x"),
                format: "png".into(),
                data: vec![1, 2, 3],
            },
            uv_coordinates: vec![UvCoordinate { u: 0.5, v: 0.25 }],
            text: "T".into(),
            mesh_resource: String::new(),
            mesh_file: MeshFile {
                filename: "m".into(),
                data: vec![9],
            },
            mesh_use_embedded_materials: false,
        }),
    ];
    let point = |t: f64, n: usize| JointTrajectoryPoint {
        positions: (0..n).map(|i| 0.1 * i as f64 - t).collect(),
        velocities: vec![0.5; n],
        accelerations: Vec::new(),
        effort: Vec::new(),
        time_from_start: Duration::from_secs(t),
    };
    let twist = Twist {
        linear: Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        },
        angular: Vector3::default(),
    };
    let multi = MultiDofJointTrajectoryPoint {
        transforms: vec![transform("x").transform],
        velocities: vec![twist],
        accelerations: Vec::new(),
        time_from_start: Duration::from_secs(0.25),
    };
    let joints: Vec<String> = ["shoulder_pan_joint", "elbow_joint", "wrist_3_joint"]
        .map(String::from)
        .into();
    let goal = FollowJointTrajectoryGoal {
        trajectory: JointTrajectory {
            header: header(""),
            joint_names: joints.clone(),
            points: vec![point(0.5, 3), point(1.25, 3)],
        },
        multi_dof_trajectory: MultiDofJointTrajectory {
            header: header("world"),
            joint_names: vec!["base".into()],
            points: vec![multi.clone()],
        },
        path_tolerance: vec![JointTolerance {
            name: "elbow_joint".into(),
            position: 0.01,
            velocity: 0.0,
            acceleration: -1.0,
        }],
        component_path_tolerance: vec![JointComponentTolerance {
            joint_name: "base".into(),
            component: 4,
            position: 0.1,
            velocity: 0.2,
            acceleration: 0.3,
        }],
        goal_tolerance: Vec::new(),
        component_goal_tolerance: Vec::new(),
        goal_time_tolerance: Duration::from_secs(0.5),
    };
    let cases = cases.into_iter().chain([
        case(&point(0.002, 6)),
        case(&goal),
        case(&FollowJointTrajectoryResult {
            error_code: FollowJointTrajectoryResult::INVALID_GOAL,
            error_string: "joint `elbow` is not one of the controller's".into(),
        }),
        case(&FollowJointTrajectoryFeedback {
            header: header("base_link"),
            joint_names: joints,
            desired: point(0.5, 3),
            actual: point(0.5, 3),
            error: point(0.0, 3),
            multi_dof_joint_names: Vec::new(),
            multi_dof_desired: multi,
            multi_dof_actual: MultiDofJointTrajectoryPoint::default(),
            multi_dof_error: MultiDofJointTrajectoryPoint::default(),
        }),
    ]);
    let id = Uuid {
        uuid: std::array::from_fn(|i| i as u8 * 17),
    };
    let info = GoalInfo {
        goal_id: id,
        stamp: Time::from_secs(12.5),
    };
    let cases = cases.chain([
        case(&GoalStatusArray {
            status_list: vec![
                GoalStatus {
                    goal_info: info,
                    status: GoalStatus::EXECUTING,
                },
                GoalStatus::default(),
            ],
        }),
        case(&CancelGoalRequest { goal_info: info }),
        case(&CancelGoalResponse {
            return_code: CancelGoalResponse::ERROR_NONE,
            goals_canceling: vec![info],
        }),
        case(&FollowJointTrajectorySendGoalRequest {
            goal_id: id,
            goal: FollowJointTrajectoryGoal::default(),
        }),
        case(&FollowJointTrajectorySendGoalResponse {
            accepted: true,
            stamp: info.stamp,
        }),
        case(&FollowJointTrajectoryGetResultRequest { goal_id: id }),
        case(&FollowJointTrajectoryGetResultResponse {
            status: GoalStatus::ABORTED,
            result: FollowJointTrajectoryResult {
                error_code: FollowJointTrajectoryResult::PATH_TOLERANCE_VIOLATED,
                error_string: "protective stop".into(),
            },
        }),
        case(&FollowJointTrajectoryFeedbackMessage {
            goal_id: id,
            feedback: FollowJointTrajectoryFeedback::default(),
        }),
    ]);
    let cases: Vec<_> = cases.collect();
    let input: Vec<Value> = cases
        .iter()
        .map(|(name, value, _)| json!({"type": name, "value": value}))
        .collect();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_layouts.py");
    let mut child = Command::new(python())
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&input).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "ros2_layouts.py failed (./scripts/test installs cyclonedds==11.0.1 in .venv): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(reference.len(), cases.len());
    for ((name, _, ours), theirs) in cases.iter().zip(&reference) {
        assert_eq!(theirs["typename"], name.as_str());
        assert_eq!(
            theirs["hex"].as_str().unwrap(),
            ours,
            "{name}: Cyclone DDS's bytes, then ours"
        );
    }
}

#[test]
fn times_are_split_into_seconds_and_nanoseconds() {
    assert_eq!(
        Time::from_secs(2.5),
        Time {
            sec: 2,
            nanosec: 500_000_000
        }
    );
    assert_eq!(
        Time::from_secs(-0.25),
        Time {
            sec: -1,
            nanosec: 750_000_000
        }
    );
    assert_eq!(Time::from_secs(f64::NAN), Time::default());
    assert_eq!(Time::from_secs(1e12).sec, i32::MAX);
    assert_eq!(
        JointState::dds_type_name(),
        "sensor_msgs::msg::dds_::JointState_"
    );
    assert_eq!(
        TfMessage::dds_type_name(),
        "tf2_msgs::msg::dds_::TFMessage_"
    );
    assert_eq!(
        FollowJointTrajectoryGoal::dds_type_name(),
        "control_msgs::action::dds_::FollowJointTrajectory_Goal_"
    );
    assert_eq!(
        CancelGoalRequest::dds_type_name(),
        "action_msgs::srv::dds_::CancelGoal_Request_"
    );
    assert_eq!(Duration::from_secs(-0.25).as_secs(), -0.25);
}
