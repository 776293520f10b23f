//! `--ros2` seen from the other side: a Cyclone DDS reader (PyPI `cyclonedds`, not urdraw's
//! code; `ros2_reader.py`) in a network namespace of its own (no way out) receives
//! `draw t --ros2 --realtime`'s `joint_states`, `tf`, `tf_static` and markers under the
//! namespace asked for, with the values of the run's own record.

use std::process::Command;

use serde_json::Value;
use urdraw_kin::{JointVector, fk, frame};

use crate::support::floats;

/// `sh -c script` in a network namespace of its own, with nothing outside it: loopback, and a
/// veth pair whose two ends are both in it (RustDDS 0.11 uses no loopback interface, for
/// unicast or multicast), multicast routed on it for DDS discovery; and DDS domain `domain`.
/// The script runs once the network is up (exit status 3 if it could not be made); arguments
/// added to the command are its `$@`.
pub(crate) fn in_dds_namespace(script: &str, domain: &str) -> Command {
    let mut command = Command::new("unshare");
    command
        .args([
            "-n",
            "sh",
            "-c",
            &format!(
                "ip link set lo up && ip link add dds0 type veth peer name dds1 && ip link set dds1 up \
                 && ip addr add 10.200.0.1/24 dev dds0 && ip link set dds0 multicast on up \
                 && ip route add 224.0.0.0/4 dev dds0 || exit 3\n{script}"
            ),
            "sh",
        ])
        .env("ROS_DOMAIN_ID", domain);
    command
}

#[test]
fn a_cyclone_dds_reader_gets_every_joint_state_and_the_tool_pose_of_the_run() {
    let _machine = crate::alone();
    let python = crate::sim_server::python();
    let dir = crate::support::out_dir("ros2");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ros2_reader.py");
    let out = dir.join("run");
    let output = in_dds_namespace("exec \"$@\"", "42")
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
        "\"$URDRAW\" sim-server --host 127.0.0.1 --ros2 --ros2-namespace arm1 --initial-joints {arm1} </dev/null >/dev/null 2>&1 &
         p1=$!
         \"$URDRAW\" sim-server --host 127.0.0.2 --ros2 --ros2-namespace arm2 --ros2-no-tool0-tf --initial-joints {arm2} </dev/null >/dev/null 2>&1 &
         p2=$!
         \"$PY\" \"$READER\" arm1 --seconds 8 > \"$OUT/arm1.json\" &
         r1=$!
         \"$PY\" \"$READER\" arm2 --seconds 8 > \"$OUT/arm2.json\"
         wait $r1
         kill $p1 $p2; wait"
    );
    let status = in_dds_namespace(&script, "43")
        .env("URDRAW", env!("CARGO_BIN_EXE_urdraw"))
        .env("PY", &python)
        .env("READER", &reader)
        .env("OUT", &*dir)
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
