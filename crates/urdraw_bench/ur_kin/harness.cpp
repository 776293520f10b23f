// Times ROS-Industrial's ur_kinematics (`ur_kin.cpp`, built with -DUR5_PARAMS) on the inputs
// of urdraw's kinematics benchmark (crates/urdraw_bench/benches/kinematics.rs), so that the two
// can be compared in one run on one machine (issue 24). `scripts/bench-vs-ur-kin` builds this
// file with ur_kin.cpp in a scratch folder outside the repository and runs it; ur_kin.cpp and
// its header are never part of this repository (only their declared API is used here).
//
// The inputs are the Rust benchmark's: 4,096 configurations from the same xorshift64 generator
// and seed, each joint π·(2u − 1) with u = (state >> 11) / 2^53, six joints per configuration
// in order; the IK goals are ur_kin's own FK of those configurations (its base and tool frames
// differ from urdraw's, so its goals are its own). Each measurement is one call per iteration,
// the inputs cycling as in the Rust benchmark; it reports the best (and the median) of REPS
// loops of many calls, in ns per call.
//
// Usage: harness [REPS]   (default 21)
// Output, one `ur_kin KEY VALUE` a line:
//   fk_ns, ik_ns                   best of REPS, ns per call
//   fk_ns_median, ik_ns_median     median of REPS
//   ik_solved_fraction             poses for which `inverse` returns at least one solution
//   ik_exact_fraction              poses with a returned solution whose FK is the pose (1e-9)
//   ik_has_original_fraction       poses among whose solutions is the configuration itself
//   ik_mean_solutions, ik_max_error (largest |FK(solution) − pose| entry over all solutions)
//   configurations, q_checksum, q0 (to check that the inputs are the Rust benchmark's)
#include <ur_kinematics/ur_kin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;  // std::f64::consts::PI, the same double
constexpr std::size_t kConfigurations = 4096;

// The Rust benchmark's `random_configurations` (crates/urdraw_bench/src/lib.rs), step for
// step. Every operation is exact or one rounding (the integer-to-double conversion of a
// 53-bit value and the division by 2^53 are exact, and so is 2u, so even a fused 2u − 1
// rounds the same), hence bit-identical to Rust.
std::vector<double> random_configurations(std::size_t n) {
  std::uint64_t state = 0x2545F4914F6CDD1DULL;
  std::vector<double> qs(6 * n);
  for (double& q : qs) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    const double u = static_cast<double>(state >> 11) / static_cast<double>(1ULL << 53);
    q = kPi * (2.0 * u - 1.0);
  }
  return qs;
}

// What Rust's `black_box` does: the compiler must assume that the pointed-to memory is read
// and written here, so it can neither skip a call's work nor hoist it out of the loop.
inline void escape(const void* p) { asm volatile("" : : "g"(p) : "memory"); }
template <class T>
inline T* opaque(T* p) {
  asm volatile("" : "+r"(p));
  return p;
}

volatile double g_sink;  // the results are summed into this at the end

struct Timing {
  double best_ns;
  double median_ns;
};

// Runs `loop(calls)` (which makes `calls` calls) once to warm up, then `reps` times, and
// returns the best and the median time per call.
template <class Loop>
Timing time_per_call(Loop&& loop, long calls, int reps) {
  using clock = std::chrono::steady_clock;
  loop(calls / 4);
  std::vector<double> per_call;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = clock::now();
    loop(calls);
    const auto t1 = clock::now();
    per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / calls);
  }
  std::sort(per_call.begin(), per_call.end());
  return {per_call.front(), per_call[per_call.size() / 2]};
}

// The smallest difference of two angles modulo 2π (ur_kin returns angles in [0, 2π)).
double angle_distance(double a, double b) {
  const double d = std::fmod(std::fabs(a - b), 2.0 * kPi);
  return std::min(d, 2.0 * kPi - d);
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 21;
  if (reps < 1) {
    std::fprintf(stderr, "harness: REPS must be a positive integer, got '%s'\n", argv[1]);
    return 2;
  }
  const std::vector<double> qs = random_configurations(kConfigurations);
  const std::size_t n = kConfigurations;
  std::vector<double> goals(16 * n);
  for (std::size_t k = 0; k < n; ++k) ur_kinematics::forward(&qs[6 * k], &goals[16 * k]);

  // Sanity: FK followed by IK.
  std::size_t solved = 0, exact = 0, has_original = 0, total_solutions = 0;
  double max_error = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    double sols[8 * 6];
    const int m = ur_kinematics::inverse(&goals[16 * k], sols, 0.0);
    total_solutions += m;
    if (m > 0) ++solved;
    bool any_exact = false, any_original = false;
    for (int s = 0; s < m; ++s) {
      double t[16];
      ur_kinematics::forward(&sols[6 * s], t);
      double err = 0.0;
      for (int i = 0; i < 12; ++i) err = std::max(err, std::fabs(t[i] - goals[16 * k + i]));
      if (!(err == err)) err = INFINITY;  // NaN
      max_error = std::max(max_error, err);
      if (err < 1e-9) any_exact = true;
      double dq = 0.0;
      for (int j = 0; j < 6; ++j) dq = std::max(dq, angle_distance(sols[6 * s + j], qs[6 * k + j]));
      if (dq < 1e-6) any_original = true;
    }
    exact += any_exact;
    has_original += any_original;
  }

  double fk_acc = 0.0;
  const Timing fk = time_per_call(
      [&](long calls) {
        std::size_t k = 0;
        double t[16];
        const double* q = qs.data();
        for (long i = 0; i < calls; ++i) {
          k = (k + 1) % n;
          ur_kinematics::forward(opaque(q) + 6 * k, t);
          escape(t);
          fk_acc += t[3];
        }
      },
      4096L * 64, reps);

  long ik_acc = 0;
  const Timing ik = time_per_call(
      [&](long calls) {
        std::size_t k = 0;
        double sols[8 * 6];
        const double* g = goals.data();
        for (long i = 0; i < calls; ++i) {
          k = (k + 1) % n;
          ik_acc += ur_kinematics::inverse(opaque(g) + 16 * k, sols, 0.0);
          escape(sols);
        }
      },
      4096L * 8, reps);
  g_sink = fk_acc + static_cast<double>(ik_acc);

  double checksum = 0.0;
  for (double q : qs) checksum += q;
  std::printf("ur_kin configurations %zu\n", n);
  std::printf("ur_kin q_checksum %.17g\n", checksum);
  std::printf("ur_kin q0 %.17g %.17g %.17g %.17g %.17g %.17g\n", qs[0], qs[1], qs[2], qs[3], qs[4],
              qs[5]);
  std::printf("ur_kin reps %d\n", reps);
  std::printf("ur_kin fk_ns %.1f\n", fk.best_ns);
  std::printf("ur_kin fk_ns_median %.1f\n", fk.median_ns);
  std::printf("ur_kin ik_ns %.1f\n", ik.best_ns);
  std::printf("ur_kin ik_ns_median %.1f\n", ik.median_ns);
  std::printf("ur_kin ik_solved_fraction %.4f\n", static_cast<double>(solved) / n);
  std::printf("ur_kin ik_exact_fraction %.4f\n", static_cast<double>(exact) / n);
  std::printf("ur_kin ik_has_original_fraction %.4f\n", static_cast<double>(has_original) / n);
  std::printf("ur_kin ik_mean_solutions %.3f\n", static_cast<double>(total_solutions) / n);
  std::printf("ur_kin ik_max_error %.3g\n", max_error);
  return 0;
}
