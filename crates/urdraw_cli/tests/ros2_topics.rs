//! `--ros2` seen from the other side: a Cyclone DDS reader (PyPI `cyclonedds`, not urdraw's
//! code; `ros2_reader.py`) in a network namespace of its own (no way out) receives
//! `draw t --ros2 --realtime`'s `joint_states`, `tf`, `tf_static` and markers under the
//! namespace asked for, with the values of the run's own record.

use std::process::Command;

use serde_json::Value;
use urdraw_kin::{JointVector, fk, frame};

use crate::support::floats;

#[test]
fn a_cyclone_dds_reader_gets_every_joint_state_and_the_tool_pose_of_the_run() {
    let _machine = crate::alone();
    let python = crate::sim_server::python();
    let dir = crate::support::out_dir("ros2");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_reader.py");
    let out = dir.join("run");
    // A network namespace of its own, with nothing outside it: loopback, and a veth pair
    // whose two ends are both in it (RustDDS 0.11 uses no loopback interface, for unicast or
    // multicast), multicast routed on it for DDS discovery; and a domain of its own.
    let output = Command::new("unshare")
        .args([
            "-n",
            "sh",
            "-c",
            "ip link set lo up && ip link add dds0 type veth peer name dds1 && ip link set dds1 up \
             && ip addr add 10.200.0.1/24 dev dds0 && ip link set dds0 multicast on up \
             && ip route add 224.0.0.0/4 dev dds0 && exec \"$@\"",
            "sh",
        ])
        .arg(&python)
        .arg(&script)
        .arg("arm1")
        .arg("--")
        .arg(env!("CARGO_BIN_EXE_urdraw"))
        .args([
            "draw",
            "t",
            "--ros2",
            "--ros2-namespace",
            "arm1",
            "--realtime",
        ])
        .args(["--method", "ik", "--quiet", "--out"])
        .arg(&out)
        .env("ROS_DOMAIN_ID", "42")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let r: Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| {
            panic!(
                "no result from ros2_reader.py (./scripts/test installs cyclonedds in .venv; unshare needs root or CAP_SYS_ADMIN): {stdout}\n{}",
                String::from_utf8_lossy(&output.stderr)
            )
        });
    assert_eq!(r["exit"], 0, "{}", r["stderr"]);
    assert_eq!(
        r["typenames"]["joint_states"],
        "sensor_msgs::msg::dds_::JointState_"
    );
    assert_eq!(r["typenames"]["tf"], "tf2_msgs::msg::dds_::TFMessage_");
    assert_eq!(
        r["typenames"]["plan"],
        "visualization_msgs::msg::dds_::Marker_"
    );
    // The run's own states.
    let states: Vec<Vec<f64>> = std::fs::read_to_string(out.join("ik/run.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|e| e["event"] == "state")
        .map(|e| floats(&e["q"]))
        .collect();
    let received = r["joint_states"].as_array().unwrap();
    eprintln!(
        "ros2: {} joint states, {} tf of the run's {} states",
        received.len(),
        r["tf"].as_array().map_or(0, Vec::len),
        states.len()
    );
    assert!(
        received.len() as f64 >= 0.95 * states.len() as f64,
        "{} of the run's {} states",
        received.len(),
        states.len()
    );
    // In order, each the positions of a recorded state (to 1e-9 rad: the record rounds to
    // 0.1 nrad), with UR's joint names.
    let mut k = 0;
    for m in received {
        let q = floats(&m["position"]);
        while k < states.len() && q.iter().zip(&states[k]).any(|(a, b)| (a - b).abs() > 1e-9) {
            k += 1;
        }
        assert!(
            k < states.len(),
            "a joint state that is no recorded state: {m}"
        );
        assert_eq!(m["name"][0], "shoulder_pan_joint");
        assert_eq!(m["name"][5], "wrist_3_joint");
        assert_eq!(m["frame"], "base_link");
    }
    // tf: tool0 in base_link as urdraw's FK has it, for the state of the same stamp.
    let tfs = r["tf"].as_array().unwrap();
    assert!(
        tfs.len() as f64 >= 0.95 * states.len() as f64,
        "{} tf",
        tfs.len()
    );
    let model = urdraw_kin::DhModel::ur5();
    let mut checked = 0;
    for (m, t) in received.iter().zip(tfs) {
        let q = JointVector::from_iterator(floats(&m["position"]));
        let expected =
            (frame::base_link_from_base() * fk::base_from_tool0(&model, &q)).translation();
        let got = floats(&t["tool0"]["t"]);
        assert_eq!(t["tool0"]["parent"], "base_link");
        if m["stamp"] != t["tool0"]["stamp"] && received.len() != tfs.len() {
            continue;
        }
        let off = ((got[0] - expected.x).powi(2)
            + (got[1] - expected.y).powi(2)
            + (got[2] - expected.z).powi(2))
        .sqrt();
        assert!(off <= 1e-9, "tool0 {off:e} m from FK");
        checked += 1;
    }
    assert!(
        checked as f64 >= 0.95 * states.len() as f64,
        "{checked} tf checked"
    );
    let pen = floats(&tfs[0]["pen_tip"]["t"]);
    assert!(
        (pen[1] + 0.049).abs() < 1e-12 && (pen[2] - 0.12228).abs() < 1e-12,
        "{pen:?}"
    );
    // The board, latched, and the plan (the T's two strokes: two segments) and some ink.
    assert_eq!(r["tf_static"][0]["board"]["parent"], "base_link");
    assert_eq!(r["plan_points"], serde_json::json!([4]));
    let ink: u64 = r["ink_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert!(ink > 100, "{ink} ink points");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two virtual controllers on one domain, in namespaces `arm1` and `arm2`, each read by a
/// Cyclone DDS reader of its namespace: each reader gets its own arm's joints (where each
/// was started) and its speed scaling, and none of the other's; arm2, with
/// `--ros2-no-tool0-tf`, no `base_link`→`tool0`.
#[test]
fn two_sim_servers_in_namespaces_are_each_seen_by_their_own_reader_alone() {
    let _machine = crate::alone();
    let python = crate::sim_server::python();
    let dir = crate::support::out_dir("ros2-arms");
    std::fs::create_dir_all(&dir).unwrap();
    let reader = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_reader.py");
    let (arm1, arm2) = (
        "2.7498,-1.0955,1.668,0.9983,1.5708,-1.9626",
        "2.9779,-1.0733,1.6324,1.0117,1.5708,-1.7345",
    );
    let script = format!(
        "ip link set lo up && ip link add dds0 type veth peer name dds1 && ip link set dds1 up \
         && ip addr add 10.200.0.1/24 dev dds0 && ip link set dds0 multicast on up \
         && ip route add 224.0.0.0/4 dev dds0 || exit 3
         \"$URDRAW\" sim-server --host 127.0.0.1 --ros2 --ros2-namespace arm1 --initial-joints {arm1} </dev/null >/dev/null 2>&1 &
         p1=$!
         \"$URDRAW\" sim-server --host 127.0.0.2 --ros2 --ros2-namespace arm2 --ros2-no-tool0-tf --initial-joints {arm2} </dev/null >/dev/null 2>&1 &
         p2=$!
         \"$PY\" \"$READER\" arm1 --seconds 8 > \"$OUT/arm1.json\" &
         r1=$!
         \"$PY\" \"$READER\" arm2 --seconds 8 > \"$OUT/arm2.json\"
         wait $r1
         kill $p1 $p2; wait"
    );
    let status = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .env("URDRAW", env!("CARGO_BIN_EXE_urdraw"))
        .env("PY", &python)
        .env("READER", &reader)
        .env("OUT", &*dir)
        .env("ROS_DOMAIN_ID", "43")
        .status()
        .unwrap();
    assert!(status.success() || status.code() == Some(143), "{status}");
    for (ns, mine, other) in [("arm1", arm1, arm2), ("arm2", arm2, arm1)] {
        let text = std::fs::read_to_string(dir.join(format!("{ns}.json"))).unwrap_or_default();
        let r: Value = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("{ns}: no result from ros2_reader.py ({e}): {text}"));
        let q = |s: &str| -> Vec<f64> { s.split(',').map(|v| v.parse().unwrap()).collect() };
        let (mine, other) = (q(mine), q(other));
        let states = r["joint_states"].as_array().unwrap();
        // 500 Hz for the seconds after discovery: hundreds at least.
        assert!(states.len() > 500, "{ns}: {} joint states", states.len());
        for m in states {
            let p = floats(&m["position"]);
            let near = |a: &[f64]| p.iter().zip(a).all(|(x, y)| (x - y).abs() < 1e-3);
            assert!(near(&mine) && !near(&other), "{ns}: {p:?}");
        }
        let tf = r["tf"].as_array().unwrap();
        assert!(!tf.is_empty(), "{ns}: no tf");
        // arm2 leaves base_link→tool0 to a robot_state_publisher (--ros2-no-tool0-tf).
        assert!(
            tf.iter()
                .all(|t| t.get("pen_tip").is_some() && t.get("tool0").is_some() == (ns == "arm1")),
            "{ns}: {}",
            tf[0]
        );
        // Percent, as UR's broadcaster publishes it.
        let scaling = r["speed_scaling"].as_array().unwrap();
        assert!(
            !scaling.is_empty() && scaling.iter().all(|v| v == 100.0),
            "{ns}: {scaling:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The distance from `p` to the polyline through `path`, rad (largest joint, from the
/// nearest point of the nearest segment).
fn distance_to_path(p: &[f64], path: &[Vec<f64>]) -> f64 {
    path.windows(2)
        .map(|w| {
            let d: Vec<f64> = w[1].iter().zip(&w[0]).map(|(b, a)| b - a).collect();
            let dd: f64 = d.iter().map(|x| x * x).sum();
            let f = if dd > 0.0 {
                (p.iter()
                    .zip(&w[0])
                    .zip(&d)
                    .map(|((x, a), e)| (x - a) * e)
                    .sum::<f64>()
                    / dd)
                    .clamp(0.0, 1.0)
            } else {
                0.0
            };
            p.iter()
                .zip(&w[0])
                .zip(&d)
                .map(|((x, a), e)| (x - (a + e * f)).abs())
                .fold(0.0, f64::max)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The sim-server's `FollowJointTrajectory` action driven by a client that is not urdraw's
/// code (`ros2_action_client.py`: Cyclone DDS, the action's services as `rmw_cyclonedds_cpp`
/// carries them), judged from the arm's own `joint_states`: a goal of five points moves the
/// arm through each within 1 mrad with feedback at 50 Hz or more and a program running,
/// `SUCCEEDED`; a goal with a wrong joint name ends `INVALID_GOAL`, nothing moving; a cancel
/// brings the arm to rest within 100 ms, `CANCELED`; the program stopped from the dashboard
/// ends a goal `PATH_TOLERANCE_VIOLATED`.
#[test]
fn a_cyclone_dds_action_client_drives_the_sim_server_through_a_trajectory_and_cancels_one() {
    let _machine = crate::alone();
    let python = crate::sim_server::python();
    let dir = crate::support::out_dir("ros2-action");
    std::fs::create_dir_all(&dir).unwrap();
    let client =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_action_client.py");
    // UR's ports, free in a network namespace of its own.
    let script = "ip link set lo up && ip link add dds0 type veth peer name dds1 && ip link set dds1 up \
         && ip addr add 10.200.0.1/24 dev dds0 && ip link set dds0 multicast on up \
         && ip route add 224.0.0.0/4 dev dds0 || exit 3
         \"$URDRAW\" sim-server --ros2 --ros2-namespace arm1 </dev/null >/dev/null 2>\"$OUT/server.log\" &
         p=$!
         \"$PY\" \"$CLIENT\" arm1 29999 > \"$OUT/client.json\" 2>\"$OUT/client.log\"
         r=$?
         kill $p; wait $p
         exit $r";
    let status = Command::new("unshare")
        .args(["-n", "sh", "-c", script])
        .env("URDRAW", env!("CARGO_BIN_EXE_urdraw"))
        .env("PY", &python)
        .env("CLIENT", &client)
        .env("OUT", &*dir)
        .env("ROS_DOMAIN_ID", "44")
        .env("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
        .status()
        .unwrap();
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_default();
    let text = read("client.json");
    let r: Value = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "no result from ros2_action_client.py ({e}; {status}; ./scripts/test installs cyclonedds in .venv; unshare needs root or CAP_SYS_ADMIN): {text}\n{}\n{}",
            read("client.log"),
            read("server.log")
        )
    });
    let server_log = read("server.log");
    assert!(!server_log.contains("protective stop"), "{server_log}");
    // Five points: each on the arm's path, SUCCEEDED, with feedback and a program running.
    let five = &r["five"];
    assert_eq!(five["accepted"], true);
    assert_eq!(five["status"], 4, "{five}");
    assert_eq!(five["error_code"], 0);
    let path: Vec<Vec<f64>> = five["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| floats(&s[1]))
        .collect();
    for (i, p) in r["points"].as_array().unwrap().iter().enumerate() {
        let off = distance_to_path(&floats(p), &path);
        eprintln!("action: point {i} is {off:.2e} rad from the arm's joint_states");
        assert!(off <= 1e-3, "point {i}: {off} rad");
    }
    let (count, span) = (
        five["feedback_count"].as_f64().unwrap(),
        five["feedback_span_s"].as_f64().unwrap(),
    );
    eprintln!(
        "action: {count} feedback messages over {span:.2} s ({:.0} Hz); {} joint states; took {:.2} s",
        (count - 1.0) / span,
        path.len(),
        five["took_s"]
    );
    assert!(
        span > 2.5 && (count - 1.0) / span >= 50.0,
        "{count} in {span} s"
    );
    assert_eq!(five["feedback_last"]["names"][2], "elbow_joint");
    let running = five["running"].as_array().unwrap();
    assert!(
        !running.is_empty() && running.iter().all(|a| a == "Program running: true"),
        "{running:?}"
    );
    // A wrong joint name: INVALID_GOAL, nothing moved.
    let wrong = &r["wrong_joint"];
    assert_eq!(wrong["status"], 6, "{wrong}");
    assert_eq!(wrong["error_code"], -1);
    assert!(
        wrong["error_string"].as_str().unwrap().contains("`elbow`"),
        "{wrong}"
    );
    assert_eq!(wrong["moved_rad"], 0.0);
    // A cancel: at rest within 100 ms of the request, CANCELED.
    let cancel = &r["cancel"];
    assert_eq!(cancel["cancel"]["return_code"], 0, "{cancel}");
    assert_eq!(cancel["cancel"]["canceling"][0], cancel["goal_id"]);
    assert_eq!(cancel["status"], 5, "{cancel}");
    let sent = cancel["cancel_sent"].as_f64().unwrap();
    let states = cancel["states"].as_array().unwrap();
    let speed = |s: &Value| floats(&s[2]).iter().fold(0.0, |m: f64, v| m.max(v.abs()));
    let moving_then = states
        .iter()
        .rev()
        .find(|s| s[0].as_f64().unwrap() <= sent)
        .map_or(0.0, speed);
    let rest = states
        .iter()
        .find(|s| s[0].as_f64().unwrap() > sent && speed(s) == 0.0)
        .map(|s| s[0].as_f64().unwrap() - sent);
    eprintln!("action: cancelled at {moving_then:.2} rad/s, at rest {rest:?} s later");
    assert!(moving_then > 1.0, "{moving_then} rad/s");
    assert!(rest.is_some_and(|t| t <= 0.1), "{rest:?}");
    // The program stopped from the dashboard on the way: PATH_TOLERANCE_VIOLATED.
    let stopped = &r["stopped"];
    assert_eq!(stopped["dashboard_stop"], "Stopped", "{stopped}");
    assert_eq!(stopped["status"], 6, "{stopped}");
    assert_eq!(stopped["error_code"], -4);
    assert_eq!(stopped["error_string"], "the program was stopped");
    // The status topic has every goal's end, in order.
    let statuses: Vec<i64> = r["statuses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s[1].as_i64().unwrap())
        .collect();
    assert_eq!(statuses, [4, 6, 5, 6]);
    // Cancels of a goal that ended and of one never sent: ERROR_GOAL_TERMINATED (3) and
    // ERROR_UNKNOWN_GOAL_ID (2), as rcl answers them.
    assert_eq!(
        (r["cancel_ended"].as_i64(), r["cancel_unknown"].as_i64()),
        (Some(3), Some(2))
    );
    assert!(status.success(), "{status}");
    let _ = std::fs::remove_dir_all(&dir);
}
