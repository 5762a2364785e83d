// A closed loop through the C ABI, in C++: bearing-nav (the nonholonomic
// EKF with the exact orbit law) circles a target moving in a straight line,
// from bearings alone; the paper's LSTM, Deghat 2014, Sui 2024 and the EKF
// run beside it on the same observations.
//
//   closed_loop WEIGHTS.safetensors [STEPS]
//
// Each step prints one line: the step, then the bits (hex) of bearing-nav's
// estimate (d_x d_y v_x v_y) and command (u_x u_y), the LSTM's, Deghat's
// (d only), Sui's and the EKF's estimates, and the true range. The Rust
// example `cargo run -p bn-ffi --example closed_loop` runs the same loop on
// the Rust library directly and prints the same lines: run.sh checks that
// they are equal, bit for bit. Build with -ffp-contract=off (no fused
// multiply-add: the loop's own arithmetic must round as Rust's does).
//
// SPDX-License-Identifier: MIT OR Apache-2.0
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <vector>

#include "bearing_nav.hpp"

namespace {

std::uint32_t bits(float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, sizeof u);
  return u;
}

void put(float v) { std::printf(" %08x", static_cast<unsigned>(bits(v))); }

void put4(const bn_estimate& e) {
  put(e.relative_position.x);
  put(e.relative_position.y);
  put(e.target_velocity.x);
  put(e.target_velocity.y);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s WEIGHTS.safetensors [STEPS]\n", argv[0]);
    return 2;
  }
  long steps = 500;
  if (argc == 3) {
    char* end = nullptr;
    steps = std::strtol(argv[2], &end, 10);
    if (end == argv[2] || *end != '\0' || steps < 1 || steps > 1000000) {
      std::fprintf(stderr, "STEPS must be an integer from 1 to 1000000, not `%s`\n", argv[2]);
      return 2;
    }
  }
  std::ifstream file(argv[1], std::ios::binary);
  if (!file) {
    std::fprintf(stderr, "cannot read the weights file `%s`\n", argv[1]);
    return 1;
  }
  std::vector<std::uint8_t> weights((std::istreambuf_iterator<char>(file)),
                                    std::istreambuf_iterator<char>());

  if (bn_abi_version() != BN_ABI_VERSION) {
    std::fprintf(stderr, "library ABI %u, header ABI %u\n", bn_abi_version(), BN_ABI_VERSION);
    return 1;
  }
  const float dt = 0.02f;
  const bn_vec2 prior{7.0f, 2.0f};  // the target starts at (5, 3)
  try {
    bn_nh_ekf_config nh = bn_nh_ekf_config_default();
    nh.initial_position = prior;
    auto method = bearing_nav::Method::bearing_nav(nh, bn_exact_orbit_config_default());
    auto lstm = bearing_nav::Estimator::lstm(weights.data(), weights.size(), prior);
    bn_deghat_config dc = bn_deghat_config_default();
    dc.initial_position = prior;
    auto deghat = bearing_nav::Estimator::deghat(dc);
    bn_sui_config sc = bn_sui_config_default();
    sc.initial_position = prior;
    auto sui = bearing_nav::Estimator::sui(sc);
    bn_ekf_config ec = bn_ekf_config_default();
    ec.initial_position = prior;
    auto ekf = bearing_nav::Estimator::ekf(ec);
    weights.clear();  // decoded into the LSTM's own memory

    bn_vec2 target{5.0f, 3.0f};
    const bn_vec2 target_velocity{1.0f, 0.5f};
    bn_vec2 agent{20.0f, 3.0f};
    bn_vec2 last{0.0f, 0.0f};
    std::printf("# bn-ffi %s (ABI %u): closed loop, %ld steps\n", bn_version(), bn_abi_version(),
                steps);
    float range = 0.0f, error = 0.0f;
    for (long k = 0; k < steps; ++k) {
      const float dx = target.x - agent.x, dy = target.y - agent.y;
      range = std::sqrt(dx * dx + dy * dy);
      const bn_observation obs{{dx / range, dy / range}, last, agent};
      bn_estimate e, l, d, s, f;
      bn_vec2 u;
      bearing_nav::check(method.step(static_cast<std::uint32_t>(k), obs, e, u), "bearing-nav");
      bearing_nav::check(lstm.step(obs, l), "lstm");
      bearing_nav::check(deghat.step(obs, d), "deghat");
      bearing_nav::check(sui.step(obs, s), "sui");
      bearing_nav::check(ekf.step(obs, f), "ekf");
      std::printf("%ld", k);
      put4(e);
      put(u.x);
      put(u.y);
      put4(l);
      put(d.relative_position.x);
      put(d.relative_position.y);
      put4(s);
      put4(f);
      put(range);
      std::printf("\n");
      const float ex = e.relative_position.x - dx, ey = e.relative_position.y - dy;
      error = std::sqrt(ex * ex + ey * ey);
      agent = {agent.x + u.x * dt, agent.y + u.y * dt};
      target = {target.x + target_velocity.x * dt, target.y + target_velocity.y * dt};
      last = u;
    }
    std::printf("# last step: range %.4f m (orbit 10 m), bearing-nav estimate error %.4f m\n",
                range, error);
  } catch (const bearing_nav::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
