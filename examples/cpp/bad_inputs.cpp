// Every bad input the C ABI can be given, each checked for its status code,
// run under AddressSanitizer and UBSan by run.sh: null pointers, memory too
// small or misaligned, out-of-range parameters, NaN inputs, truncated and
// corrupt weights, handles that are not handles. Nothing may crash, read
// out of bounds or return BN_OK.
//
//   bad_inputs WEIGHTS.safetensors
//
// SPDX-License-Identifier: MIT OR Apache-2.0
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "bearing_nav.hpp"

namespace {

int failures = 0;
int checks = 0;

void expect(bn_status got, bn_status want, const std::string& what) {
  ++checks;
  if (got != want) {
    ++failures;
    std::printf("FAIL %s: got %s, want %s\n", what.c_str(), bn_status_name(got),
                bn_status_name(want));
  }
}

void expect_true(bool ok, const std::string& what) {
  ++checks;
  if (!ok) {
    ++failures;
    std::printf("FAIL %s\n", what.c_str());
  }
}

bool all_nan(const bn_estimate& e) {
  return std::isnan(e.relative_position.x) && std::isnan(e.relative_position.y) &&
         std::isnan(e.target_velocity.x) && std::isnan(e.target_velocity.y);
}

const float kNaN = std::numeric_limits<float>::quiet_NaN();

/// BN_ALIGN-aligned memory of `size` bytes (at least 1).
bearing_nav::Memory memory(std::size_t size) { return bearing_nav::Memory(size); }

void null_and_memory() {
  const bn_deghat_config c = bn_deghat_config_default();
  const std::size_t n = bn_estimator_size(BN_ESTIMATOR_DEGHAT);
  auto m = memory(n + BN_ALIGN);
  bn_estimator* h = reinterpret_cast<bn_estimator*>(1);
  expect(bn_deghat_init(nullptr, n, &c, &h), BN_ERR_NULL_POINTER, "init: null memory");
  expect_true(h == nullptr, "init: null memory leaves *out null");
  expect(bn_deghat_init(m.data(), n, &c, nullptr), BN_ERR_NULL_POINTER, "init: null out");
  expect(bn_deghat_init(m.data(), n, nullptr, &h), BN_ERR_NULL_POINTER, "init: null config");
  expect(bn_deghat_init(m.data(), n - 1, &c, &h), BN_ERR_MEMORY_TOO_SMALL, "init: 1 byte short");
  expect(bn_deghat_init(m.data(), 0, &c, &h), BN_ERR_MEMORY_TOO_SMALL, "init: 0 bytes");
  for (std::size_t off = 1; off < BN_ALIGN; ++off) {
    expect(bn_deghat_init(m.data() + off, n, &c, &h), BN_ERR_MISALIGNED,
           "init: misaligned by " + std::to_string(off));
  }
  expect(bn_deghat_init(m.data(), n, &c, &h), BN_OK, "init: good");
  bn_observation obs{{1.0f, 0.0f}, {0.0f, 0.0f}, {0.0f, 0.0f}};
  bn_estimate e;
  expect(bn_estimator_step(nullptr, &obs, &e), BN_ERR_NULL_POINTER, "step: null handle");
  expect_true(all_nan(e), "step: null handle writes NaN");
  expect(bn_estimator_step(h, nullptr, &e), BN_ERR_NULL_POINTER, "step: null observation");
  expect(bn_estimator_step(h, &obs, nullptr), BN_ERR_NULL_POINTER, "step: null estimate");
  expect(bn_estimator_step(reinterpret_cast<bn_estimator*>(m.data() + 4), &obs, &e),
         BN_ERR_MISALIGNED, "step: misaligned handle");
  expect(bn_estimator_reset(nullptr), BN_ERR_NULL_POINTER, "reset: null handle");
  std::uint32_t kind = 0;
  expect(bn_estimator_kind(h, &kind), BN_OK, "kind");
  expect_true(kind == BN_ESTIMATOR_DEGHAT, "kind is DEGHAT");
  expect(bn_estimator_kind(h, nullptr), BN_ERR_NULL_POINTER, "kind: null out");
}

void bad_handles() {
  auto zeros = memory(4096);
  std::memset(zeros.data(), 0, 4096);
  bn_observation obs{{1.0f, 0.0f}, {0.0f, 0.0f}, {0.0f, 0.0f}};
  bn_estimate e;
  bn_vec2 u;
  expect(bn_estimator_step(reinterpret_cast<bn_estimator*>(zeros.data()), &obs, &e),
         BN_ERR_BAD_HANDLE, "step: zeroed memory as a handle");
  std::memset(zeros.data(), 0xA5, 4096);
  expect(bn_estimator_step(reinterpret_cast<bn_estimator*>(zeros.data()), &obs, &e),
         BN_ERR_BAD_HANDLE, "step: garbage memory as a handle");
  // An estimator passed as a controller and as a method, and back.
  const bn_deghat_config c = bn_deghat_config_default();
  auto m = memory(bn_estimator_size(BN_ESTIMATOR_DEGHAT));
  bn_estimator* h = nullptr;
  expect(bn_deghat_init(m.data(), m.size(), &c, &h), BN_OK, "deghat init");
  bn_estimate good{};
  good.relative_position = {-10.0f, 0.0f};
  expect(bn_controller_step(reinterpret_cast<bn_controller*>(h), 0, {1.0f, 0.0f}, &good, &u),
         BN_ERR_BAD_HANDLE, "controller step on an estimator handle");
  expect_true(std::isnan(u.x) && std::isnan(u.y), "bad handle: command NaN");
  expect(bn_method_step(reinterpret_cast<bn_method*>(h), 0, &obs, &e, &u), BN_ERR_BAD_HANDLE,
         "method step on an estimator handle");
  expect(bn_controller_reset(reinterpret_cast<bn_controller*>(h)), BN_ERR_BAD_HANDLE,
         "controller reset on an estimator handle");
  expect(bn_method_reset(nullptr), BN_ERR_NULL_POINTER, "method reset: null");
}

void bad_parameters() {
  auto m = memory(1 << 16);
  bn_estimator* h = nullptr;
  bn_deghat_config d = bn_deghat_config_default();
  d.gain = kNaN;
  expect(bn_deghat_init(m.data(), m.size(), &d, &h), BN_ERR_BAD_PARAMETER, "deghat: NaN gain");
  d = bn_deghat_config_default();
  d.dt = -0.02f;
  expect(bn_deghat_init(m.data(), m.size(), &d, &h), BN_ERR_BAD_PARAMETER, "deghat: dt < 0");
  d = bn_deghat_config_default();
  d.initial_position.x = std::numeric_limits<float>::infinity();
  expect(bn_deghat_init(m.data(), m.size(), &d, &h), BN_ERR_BAD_PARAMETER,
         "deghat: infinite prior");
  bn_sui_config s = bn_sui_config_default();
  s.velocity_gain = 0.0f;
  expect(bn_sui_init(m.data(), m.size(), &s, &h), BN_ERR_BAD_PARAMETER, "sui: zero gain");
  bn_ekf_config e = bn_ekf_config_default();
  e.latency_steps = 32;
  expect(bn_ekf_init(m.data(), m.size(), &e, &h), BN_ERR_BAD_PARAMETER, "ekf: latency 32");
  e = bn_ekf_config_default();
  e.bearing_std = kNaN;
  expect(bn_ekf_init(m.data(), m.size(), &e, &h), BN_ERR_BAD_PARAMETER, "ekf: NaN noise");
  bn_nh_ekf_config n = bn_nh_ekf_config_default();
  n.max_speed = -1.0f;
  expect(bn_nh_ekf_init(m.data(), m.size(), &n, &h), BN_ERR_BAD_PARAMETER, "nh-ekf: speed < 0");
  bn_controller* k = nullptr;
  bn_exact_orbit_config o = bn_exact_orbit_config_default();
  o.steer = 7;
  expect(bn_exact_orbit_init(m.data(), m.size(), &o, &k), BN_ERR_BAD_PARAMETER,
         "exact orbit: unknown steer");
  o = bn_exact_orbit_config_default();
  o.gains.d_star = 0.0f;
  expect(bn_exact_orbit_init(m.data(), m.size(), &o, &k), BN_ERR_BAD_PARAMETER,
         "exact orbit: d* = 0");
  bn_gains g = bn_gains_default();
  g.k_r = kNaN;
  expect(bn_deghat_controller_init(m.data(), m.size(), &g, &k), BN_ERR_BAD_PARAMETER,
         "deghat law: NaN k_r");
  bn_method* b = nullptr;
  n = bn_nh_ekf_config_default();
  o = bn_exact_orbit_config_default();
  o.dt = 0.01f;
  expect(bn_bearing_nav_init(m.data(), m.size(), &n, &o, &b), BN_ERR_BAD_PARAMETER,
         "bearing-nav: periods differ");
  expect_true(bn_estimator_size(99) == 0 && bn_estimator_size(BN_ESTIMATOR_LSTM) == 0 &&
                  bn_controller_size(0) == 0 && bn_method_size(2) == 0,
              "unknown kinds have size 0");
  // The wrapper throws with the status.
  try {
    bearing_nav::Estimator::deghat(d = bn_deghat_config{kNaN, 12.0f, {0.0f, 0.0f}});
    expect_true(false, "wrapper: a NaN period throws");
  } catch (const bearing_nav::Error& err) {
    expect(err.status(), BN_ERR_BAD_PARAMETER, "wrapper: a NaN period throws BAD_PARAMETER");
  }
}

void non_finite_inputs() {
  auto method = bearing_nav::Method::bearing_nav(bn_nh_ekf_config_default(),
                                                 bn_exact_orbit_config_default());
  bn_estimate e;
  bn_vec2 u;
  bn_observation obs{{-1.0f, 0.0f}, {0.0f, 0.0f}, {15.0f, 0.0f}};
  expect(method.step(0, obs, e, u), BN_OK, "method: good step");
  bn_observation bad = obs;
  bad.agent_position.x = kNaN;
  expect(method.step(1, bad, e, u), BN_ERR_NON_FINITE_INPUT, "method: NaN agent position");
  expect_true(all_nan(e) && std::isnan(u.x) && std::isnan(u.y), "method: NaN outputs");
  bad = obs;
  bad.bearing = {kNaN, kNaN};
  expect(method.step(2, bad, e, u), BN_OK, "method: NaN bearing is a missed measurement");
  expect_true(std::isfinite(u.x) && std::isfinite(u.y), "method: finite command on a miss");
  expect(method.step(3, obs, e, u), BN_OK, "method: recovers after the NaN");
  // A moved-from wrapper is empty: its calls get BN_ERR_NULL_POINTER.
  {
    auto a = bearing_nav::Estimator::deghat(bn_deghat_config_default());
    auto b = std::move(a);
    expect(a.step(obs, e), BN_ERR_NULL_POINTER, "wrapper: moved-from estimator");  // NOLINT
    expect(b.step(obs, e), BN_OK, "wrapper: moved-to estimator");
  }
  // A failed init leaves no handle behind in the memory it was given.
  {
    auto mem = memory(bn_estimator_size(BN_ESTIMATOR_DEGHAT));
    bn_estimator* h = nullptr;
    bn_deghat_config c = bn_deghat_config_default();
    expect(bn_deghat_init(mem.data(), mem.size(), &c, &h), BN_OK, "deghat init");
    bn_estimator* old = h;
    c.gain = -1.0f;
    expect(bn_deghat_init(mem.data(), mem.size(), &c, &h), BN_ERR_BAD_PARAMETER, "bad re-init");
    expect(bn_estimator_step(old, &obs, &e), BN_ERR_BAD_HANDLE, "the old handle is gone");
  }
  // A law that steers by the bearing cannot use a missing one.
  {
    auto law = bearing_nav::Controller::deghat(bn_gains_default());
    bn_estimate est{};
    est.relative_position = {-10.0f, 0.0f};
    expect(law.step(0, {kNaN, kNaN}, est, u), BN_ERR_NON_FINITE_INPUT, "deghat law: NaN bearing");
    bn_exact_orbit_config o = bn_exact_orbit_config_default();
    auto exact = bearing_nav::Controller::exact_orbit(o);
    expect(exact.step(0, {kNaN, kNaN}, est, u), BN_OK, "exact orbit (estimate): NaN bearing");
    o.steer = BN_STEER_BEARING;
    auto by_bearing = bearing_nav::Controller::exact_orbit(o);
    expect(by_bearing.step(0, {kNaN, kNaN}, est, u), BN_ERR_NON_FINITE_INPUT,
           "exact orbit (bearing): NaN bearing");
  }
  bad = obs;
  bad.agent_velocity = {std::numeric_limits<float>::infinity(), 0.0f};
  bn_status st = method.step(4, bad, e, u);
  expect_true(st == BN_OK || st == BN_ERR_NON_FINITE_INPUT,
              "method: infinite velocity gives OK or NON_FINITE_INPUT");

  for (int kind = 0; kind < 2; ++kind) {
    auto law = kind == 0 ? bearing_nav::Controller::exact_orbit(bn_exact_orbit_config_default())
                         : bearing_nav::Controller::deghat(bn_gains_default());
    bn_estimate est{};
    est.relative_position = {kNaN, 0.0f};
    expect(law.step(0, {1.0f, 0.0f}, est, u), BN_ERR_NON_FINITE_INPUT,
           "controller " + std::to_string(kind) + ": NaN estimate");
    expect_true(std::isnan(u.x) && std::isnan(u.y), "controller: NaN command");
    expect(bn_controller_step(nullptr, 0, {1.0f, 0.0f}, &est, &u), BN_ERR_NULL_POINTER,
           "controller: null handle");
  }
  // A huge but finite estimate: the command overflows to infinity.
  auto law = bearing_nav::Controller::exact_orbit(bn_exact_orbit_config_default());
  bn_estimate huge{};
  huge.relative_position = {3.0e38f, 3.0e38f};
  expect(law.step(0, {1.0f, 0.0f}, huge, u), BN_ERR_STEP_FAILED, "controller: overflow");
}

void weights(const std::vector<std::uint8_t>& file) {
  std::size_t size = 0;
  expect(bn_lstm_size(file.data(), file.size(), &size), BN_OK, "lstm size");
  expect_true(size > 0, "lstm size > 0");
  std::size_t unused = 1;
  expect(bn_lstm_size(nullptr, file.size(), &unused), BN_ERR_NULL_POINTER, "lstm size: null");
  expect_true(unused == 0, "lstm size: an error writes 0");
  expect(bn_lstm_size(file.data(), file.size(), nullptr), BN_ERR_NULL_POINTER,
         "lstm size: null out");
  auto m = memory(size);
  bn_estimator* h = nullptr;
  expect(bn_lstm_init(m.data(), size - 1, file.data(), file.size(), {0.0f, 0.0f}, &h),
         BN_ERR_MEMORY_TOO_SMALL, "lstm init: 1 byte short");
  expect(bn_lstm_init(m.data() + 8, size, file.data(), file.size(), {0.0f, 0.0f}, &h),
         BN_ERR_MISALIGNED, "lstm init: misaligned");
  // Every truncation up to 4 KB (the header and metadata) and every 509th
  // length after, each in a heap block of exactly its length, so that
  // AddressSanitizer sees any read past it.
  int truncated = 0;
  for (std::size_t len = 0; len < file.size(); len += (len < 4096 ? 1 : 509)) {
    std::unique_ptr<std::uint8_t[]> part(new std::uint8_t[len == 0 ? 1 : len]);
    std::memcpy(part.get(), file.data(), len);
    std::size_t s = 0;
    const bn_status a = bn_lstm_size(part.get(), len, &s);
    const bn_status b = bn_lstm_init(m.data(), size, part.get(), len, {0.0f, 0.0f}, &h);
    if (a != BN_ERR_BAD_WEIGHTS || b != BN_ERR_BAD_WEIGHTS) {
      expect(a, BN_ERR_BAD_WEIGHTS, "lstm size: truncated to " + std::to_string(len) + " bytes");
      expect(b, BN_ERR_BAD_WEIGHTS, "lstm init: truncated to " + std::to_string(len) + " bytes");
    }
    ++truncated;
  }
  expect_true(truncated > 4000, "lstm: every truncation tried");
  // Corrupt bytes: the header length, the header text, a NaN weight.
  std::vector<std::uint8_t> bad = file;
  bad[7] = 0xff;
  expect(bn_lstm_init(m.data(), size, bad.data(), bad.size(), {0.0f, 0.0f}, &h),
         BN_ERR_BAD_WEIGHTS, "lstm: huge header length");
  bad = file;
  bad[10] = '}';
  expect(bn_lstm_init(m.data(), size, bad.data(), bad.size(), {0.0f, 0.0f}, &h),
         BN_ERR_BAD_WEIGHTS, "lstm: broken header");
  bad = file;
  const float nan = kNaN;
  std::memcpy(bad.data() + bad.size() - 4, &nan, 4);
  expect(bn_lstm_init(m.data(), size, bad.data(), bad.size(), {0.0f, 0.0f}, &h),
         BN_ERR_BAD_WEIGHTS, "lstm: NaN weight");
  expect_true(h == nullptr, "lstm: a failed init leaves *out null");
  expect(bn_lstm_init(m.data(), size, file.data(), file.size(), {kNaN, 0.0f}, &h),
         BN_ERR_BAD_PARAMETER, "lstm: NaN prior");
  // And the good file still works in the same memory.
  expect(bn_lstm_init(m.data(), size, file.data(), file.size(), {0.0f, 0.0f}, &h), BN_OK,
         "lstm: good init after the bad ones");
  bn_observation obs{{-1.0f, 0.0f}, {0.0f, 0.0f}, {15.0f, 0.0f}};
  bn_estimate e;
  for (int k = 0; k < 20; ++k) expect(bn_estimator_step(h, &obs, &e), BN_OK, "lstm step");
}

void names() {
  for (int code = 0; code <= BN_ERR_INTERNAL; ++code) {
    const std::string name = bn_status_name(code);
    expect_true(name.rfind("BN_", 0) == 0 && name != "BN_UNKNOWN_STATUS",
                "status " + std::to_string(code) + " has a name");
    expect_true(std::strlen(bn_status_message(code)) > 5, "status has a message");
  }
  expect_true(std::string(bn_status_name(-1)) == "BN_UNKNOWN_STATUS", "code -1 is unknown");
  expect_true(std::string(bn_status_name(BN_ERR_INTERNAL + 1)) == "BN_UNKNOWN_STATUS",
              "code past the last is unknown");
  expect_true(bn_abi_version() == BN_ABI_VERSION, "ABI version matches the header");
  expect_true(std::strlen(bn_version()) >= 5, "version string");
  const bn_vec2 b = bn_bearing_from_angle(0.0f);
  expect_true(b.x == 1.0f && b.y == 0.0f, "bearing from angle 0");
  expect_true(std::isnan(bn_bearing_from_angle(kNaN).x), "bearing from a NaN angle is NaN");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s WEIGHTS.safetensors\n", argv[0]);
    return 2;
  }
  std::ifstream f(argv[1], std::ios::binary);
  if (!f) {
    std::fprintf(stderr, "cannot read the weights file `%s`\n", argv[1]);
    return 1;
  }
  const std::vector<std::uint8_t> file((std::istreambuf_iterator<char>(f)),
                                       std::istreambuf_iterator<char>());
  null_and_memory();
  bad_handles();
  bad_parameters();
  non_finite_inputs();
  weights(file);
  names();
  std::printf("bad_inputs: %d checks, %d failed\n", checks, failures);
  return failures == 0 ? 0 : 1;
}
