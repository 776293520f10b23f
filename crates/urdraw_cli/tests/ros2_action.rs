//! The sim-server's `FollowJointTrajectory` action (`sim-server --ros2`) driven by a client
//! that is not urdraw's code: Cyclone DDS (PyPI `cyclonedds`; `ros2_action_client.py`), in a
//! network namespace of its own, judged from the arm's own `joint_states`.

use serde_json::Value;

use crate::ros2_topics::in_dds_namespace;
use crate::support::floats;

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
    let script = "\"$URDRAW\" sim-server --ros2 --ros2-namespace arm1 </dev/null >/dev/null 2>\"$OUT/server.log\" &
         p=$!
         \"$PY\" \"$CLIENT\" arm1 29999 > \"$OUT/client.json\" 2>\"$OUT/client.log\"
         r=$?
         kill $p; wait $p
         exit $r";
    let status = in_dds_namespace(script, "44")
        .env("URDRAW", env!("CARGO_BIN_EXE_urdraw"))
        .env("PY", &python)
        .env("CLIENT", &client)
        .env("OUT", &*dir)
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
