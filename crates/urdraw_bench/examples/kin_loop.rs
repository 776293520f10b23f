//! Calls one kinematics function over the kinematics benchmark's inputs, `kin_loop WHAT N`:
//! `N` single calls (`fk`, `fk_jacobian`, `ik`: the 4,096 random configurations or their
//! poses, cycling) or `N` configurations in batches of 10,000 (`batch_fk`, `batch_ik`,
//! `batch_fk_jacobian`), and prints a checksum so that nothing is optimised away.
//!
//! On a machine whose speed drifts, compare two builds by running their `kin_loop`s
//! alternately (the ratio of the sums of several rounds), or count instructions, which do not
//! depend on the load: one call is `(Ir(N₂) − Ir(N₁)) / (N₂ − N₁)` under callgrind (valgrind
//! runs the AVX2 code, not AVX-512).
//!
//! ```sh
//! cargo build --release -p urdraw_bench --example kin_loop
//! time target/release/examples/kin_loop batch_ik 4000000
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/kin_loop fk 8192
//! ```
use std::hint::black_box;

use urdraw_bench::random_configurations;
use urdraw_kin::model::tool0_from_pen;
use urdraw_kin::{DhModel, Pose, fk, ik, jacobian};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: kin_loop fk|fk_jacobian|ik|batch_fk|batch_ik|batch_fk_jacobian N";
    let mut args = std::env::args().skip(1);
    let (Some(what), Some(n)) = (args.next(), args.next()) else {
        return Err(usage.into());
    };
    let n: usize = n
        .parse()
        .map_err(|_| format!("{usage}: not a count: {n}"))?;
    let ur5 = DhModel::ur5();
    let pen = tool0_from_pen();
    let flange = Pose::identity();
    let qs = random_configurations(4096);
    let goals: Vec<_> = qs.iter().map(|q| fk::base_from_tool0(&ur5, q)).collect();
    let batch_qs = random_configurations(10_000);
    let batch_goals = urdraw_kin::fk_batch(&ur5, &flange, &batch_qs);
    let mut batch_hints = batch_qs.clone();
    batch_hints.rotate_left(1);
    let batches = n.div_ceil(batch_qs.len());
    let mut checksum = 0.0;
    match what.as_str() {
        "fk" => {
            for k in 0..n {
                // The whole answer through black_box (as criterion's iter does): reading one
                // number of it would let the compiler drop the work on the others.
                let pose = black_box(fk::base_from_tool0(&ur5, black_box(&qs[k % 4096])));
                checksum += pose.translation().x;
            }
        }
        "fk_jacobian" => {
            for k in 0..n {
                let q = black_box(&qs[k % 4096]);
                let (_, jb) = black_box(jacobian::fk_with_body_jacobian(&ur5, &pen, q));
                checksum += jb.0[(0, 0)];
            }
        }
        "ik" => {
            for k in 0..n {
                let goal = black_box(&goals[k % 4096]);
                let solutions = black_box(ik::ik_tool0(&ur5, goal, &qs[(k + 1) % 4096]));
                checksum += solutions.len() as f64;
            }
        }
        "batch_fk" => {
            for _ in 0..batches {
                let poses = black_box(urdraw_kin::fk_batch(&ur5, &flange, black_box(&batch_qs)));
                checksum += poses.iter().map(|p| p.translation().x).sum::<f64>();
            }
        }
        "batch_ik" => {
            for _ in 0..batches {
                let goals = black_box(&batch_goals);
                let solutions = black_box(urdraw_kin::ik_batch(&ur5, &flange, goals, &batch_hints));
                checksum += solutions.iter().map(|s| s.len()).sum::<usize>() as f64;
            }
        }
        "batch_fk_jacobian" => {
            for _ in 0..batches {
                let frames =
                    black_box(urdraw_kin::jacobian_batch(&ur5, &pen, black_box(&batch_qs)));
                checksum += frames.iter().map(|(_, jb)| jb.0[(0, 0)]).sum::<f64>();
            }
        }
        other => return Err(format!("{usage}: not a function: {other}").into()),
    }
    println!("{checksum}");
    Ok(())
}
