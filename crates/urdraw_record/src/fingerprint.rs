//! What a run drew, in a few comparable numbers: `summary.json`'s `fingerprint`, which
//! `--resume` checks before anything moves.
//!
//! A resume continues a plan by waypoint name, so it is only safe when the new invocation
//! plans exactly what the interrupted one did. The fingerprint records the task, the model
//! (its D-H numbers and limits), the TCP, the board and the plan itself (every waypoint's
//! name, pen state and pose), each as a 64-bit FNV-1a digest of its numbers rounded to
//! 1 nm / 1 nrad (stable across builds and platforms, unlike std's hasher), plus the number of
//! waypoints and the first and last waypoint's position for a readable difference. The
//! inputs (an image, an SVG, a text and its font, spline points) are covered through the plan
//! they produce: inputs that plan the same waypoints draw the same thing.

use serde::{Deserialize, Serialize};
use urdraw_control::plan::Plan;
use urdraw_kin::{DhModel, Pose, Tcp, Tool0};

/// 64-bit FNV-1a over a canonical text.
#[derive(Default)]
struct Digest(String);

impl Digest {
    fn number(&mut self, v: f64) -> &mut Self {
        // 1e-9 resolution; -0 and 0 alike.
        let rounded = (v * 1e9).round();
        let rounded = if rounded == 0.0 { 0.0 } else { rounded };
        self.0.push_str(&format!("{rounded:e};"));
        self
    }

    fn numbers(&mut self, vs: impl IntoIterator<Item = f64>) -> &mut Self {
        for v in vs {
            self.number(v);
        }
        self
    }

    fn text(&mut self, s: &str) -> &mut Self {
        // Length-prefixed, so that no two texts run together the same way.
        self.0.push_str(&format!("{}:{s};", s.len()));
        self
    }

    fn hex(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.0.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{h:016x}")
    }
}

/// What a run planned to draw.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fingerprint {
    /// The board frame's digest.
    pub board: String,
    /// The first waypoint's pen position in `base`, m.
    pub first_xyz_m: Option<[f64; 3]>,
    /// The last waypoint's pen position in `base`, m.
    pub last_xyz_m: Option<[f64; 3]>,
    /// The model's name.
    pub model: String,
    /// The model's digest (D-H numbers, joint limits).
    pub model_digest: String,
    /// The plan's digest: every waypoint's name, pen state and pose.
    pub plan: String,
    /// How many waypoints the plan has.
    pub plan_waypoints: usize,
    /// `t`, `spline`, `image`, `svg` or `text`.
    pub task: String,
    /// The TCP's digest (tool0 → TCP).
    pub tcp: String,
}

impl Fingerprint {
    /// The fingerprint of `task` planned as `plan` for `model` with `tool0_from_tcp`.
    pub fn new(
        task: &str,
        model: &DhModel,
        tool0_from_tcp: &Pose<Tool0, Tcp>,
        plan: &Plan,
    ) -> Self {
        let l = model.limits();
        let model_digest = Digest::default()
            .numbers(model.a_m().iter().copied())
            .numbers(model.d_m().iter().copied())
            .numbers(model.alpha_rad().iter().copied())
            .numbers(model.theta_offset_rad().iter().copied())
            .numbers(l.position_min_rad)
            .numbers(l.position_max_rad)
            .numbers(l.speed_max_rad_per_s)
            .numbers(l.accel_max_rad_per_s2)
            .hex();
        let tcp = Digest::default()
            .numbers(tool0_from_tcp.to_matrix().iter().copied())
            .hex();
        let board = Digest::default()
            .numbers(plan.board.base_from_board.to_matrix().iter().copied())
            .hex();
        let mut digest = Digest::default();
        for w in &plan.waypoints {
            digest
                .text(&w.name)
                .text(if w.on_board { "down" } else { "up" })
                .numbers(w.base_from_tcp.to_matrix().iter().copied());
        }
        let xyz = |w: &urdraw_control::plan::Waypoint| -> [f64; 3] {
            w.base_from_tcp.translation().into()
        };
        Self {
            board,
            first_xyz_m: plan.waypoints.first().map(xyz),
            last_xyz_m: plan.waypoints.last().map(xyz),
            model: model.name().to_string(),
            model_digest,
            plan: digest.hex(),
            plan_waypoints: plan.waypoints.len(),
            task: task.to_string(),
            tcp,
        }
    }

    /// What differs from `then` (the interrupted run's), each as "what: was …, now …";
    /// empty when they are the same.
    pub fn differences(&self, then: &Fingerprint) -> Vec<String> {
        let mut out = Vec::new();
        if self.task != then.task {
            out.push(format!("task: was {}, now {}", then.task, self.task));
        }
        if self.model != then.model || self.model_digest != then.model_digest {
            out.push(if self.model == then.model {
                format!("model: the {}'s D-H numbers or limits differ", self.model)
            } else {
                format!("model: was {}, now {}", then.model, self.model)
            });
        }
        if self.tcp != then.tcp {
            out.push("TCP: a different tool0 → TCP transform".into());
        }
        if self.board != then.board {
            out.push("board: a different board frame".into());
        }
        if self.plan != then.plan {
            let mut why = Vec::new();
            if self.plan_waypoints != then.plan_waypoints {
                why.push(format!(
                    "{} waypoints then, {} now",
                    then.plan_waypoints, self.plan_waypoints
                ));
            }
            for (what, a, b) in [
                ("first", then.first_xyz_m, self.first_xyz_m),
                ("last", then.last_xyz_m, self.last_xyz_m),
            ] {
                if let (Some(a), Some(b)) = (a, b) {
                    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                        .sqrt();
                    if d > 1e-6 {
                        why.push(format!("the {what} waypoint moved {:.1} mm", d * 1e3));
                    }
                }
            }
            if why.is_empty() {
                why.push("its waypoints differ".into());
            }
            out.push(format!("plan: {}", why.join(", ")));
        }
        out
    }
}
