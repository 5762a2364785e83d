// bearing_nav.hpp: a header-only C++17 RAII wrapper over the C ABI
// (include/bearing_nav.h). Each object owns its aligned memory; nothing
// allocates after construction, so step() is safe in a control loop.
//
//   auto m = bearing_nav::Method::bearing_nav(bn_nh_ekf_config_default(),
//                                             bn_exact_orbit_config_default());
//   bn_estimate e; bn_vec2 u;
//   if (m.step(k, obs, e, u) != BN_OK) { /* hold position */ }
//
// Construction throws bearing_nav::Error (with the status) on bad input;
// step() never throws: it returns the status and writes NaN on an error.
//
// SPDX-License-Identifier: MIT OR Apache-2.0
#ifndef BEARING_NAV_HPP
#define BEARING_NAV_HPP

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <utility>

#include "bearing_nav.h"

namespace bearing_nav {

/// A failed construction: the status and what was being built.
class Error : public std::runtime_error {
 public:
  Error(bn_status status, const std::string& what)
      : std::runtime_error(what + ": " + bn_status_name(status) + " (" +
                           bn_status_message(status) + ")"),
        status_(status) {}
  bn_status status() const noexcept { return status_; }

 private:
  bn_status status_;
};

/// Memory aligned to BN_ALIGN, owned.
class Memory {
 public:
  Memory() = default;
  explicit Memory(std::size_t size)
      : size_(size),
        data_(static_cast<std::uint8_t*>(
                  ::operator new(size == 0 ? 1 : size, std::align_val_t{BN_ALIGN})),
              Free{}) {}
  std::uint8_t* data() const noexcept { return data_.get(); }
  std::size_t size() const noexcept { return size_; }

 private:
  struct Free {
    void operator()(std::uint8_t* p) const noexcept {
      ::operator delete(p, std::align_val_t{BN_ALIGN});
    }
  };
  std::size_t size_ = 0;
  std::unique_ptr<std::uint8_t, Free> data_;
};

inline void check(bn_status status, const char* what) {
  if (status != BN_OK) throw Error(status, what);
}

/// A handle and the memory it lives in, owned. Movable (the memory moves
/// with it; a moved-from handle is null, so its calls return
/// BN_ERR_NULL_POINTER), not copyable.
template <class H>
class Handle {
 public:
  Handle() = default;
  Handle(Handle&& other) noexcept
      : memory_(std::move(other.memory_)), handle_(std::exchange(other.handle_, nullptr)) {}
  Handle& operator=(Handle&& other) noexcept {
    memory_ = std::move(other.memory_);
    handle_ = std::exchange(other.handle_, nullptr);
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  /// `size` bytes of memory, then `init(memory, size, &handle)`; throws
  /// Error naming `what` if it fails.
  template <class Init>
  static Handle make(std::size_t size, const char* what, Init init) {
    Handle h;
    h.memory_ = Memory(size);
    check(init(h.memory_.data(), h.memory_.size(), &h.handle_), what);
    return h;
  }
  H* get() const noexcept { return handle_; }
  std::size_t memory_size() const noexcept { return memory_.size(); }

 private:
  Memory memory_;
  H* handle_ = nullptr;
};

/// An estimator (Deghat, Sui, the EKF, the nonholonomic EKF, the LSTM).
class Estimator {
 public:
  static Estimator deghat(const bn_deghat_config& c) {
    return make(BN_ESTIMATOR_DEGHAT, "bn_deghat_init",
                [&](std::uint8_t* m, std::size_t n, bn_estimator** h) {
                  return bn_deghat_init(m, n, &c, h);
                });
  }
  static Estimator sui(const bn_sui_config& c) {
    return make(BN_ESTIMATOR_SUI, "bn_sui_init",
                [&](std::uint8_t* m, std::size_t n, bn_estimator** h) {
                  return bn_sui_init(m, n, &c, h);
                });
  }
  static Estimator ekf(const bn_ekf_config& c) {
    return make(BN_ESTIMATOR_EKF, "bn_ekf_init",
                [&](std::uint8_t* m, std::size_t n, bn_estimator** h) {
                  return bn_ekf_init(m, n, &c, h);
                });
  }
  static Estimator nh_ekf(const bn_nh_ekf_config& c) {
    return make(BN_ESTIMATOR_NH_EKF, "bn_nh_ekf_init",
                [&](std::uint8_t* m, std::size_t n, bn_estimator** h) {
                  return bn_nh_ekf_init(m, n, &c, h);
                });
  }
  /// The paper's LSTM from the bytes of a weights file (copied in; the
  /// bytes may be freed afterwards).
  static Estimator lstm(const std::uint8_t* weights, std::size_t len, bn_vec2 initial_position) {
    std::size_t size = 0;
    check(bn_lstm_size(weights, len, &size), "bn_lstm_size");
    return Estimator(Handle<bn_estimator>::make(
        size, "bn_lstm_init", [&](std::uint8_t* m, std::size_t n, bn_estimator** h) {
          return bn_lstm_init(m, n, weights, len, initial_position, h);
        }));
  }

  /// One step; never throws. `estimate` is NaN on an error.
  bn_status step(const bn_observation& observation, bn_estimate& estimate) noexcept {
    return bn_estimator_step(h_.get(), &observation, &estimate);
  }
  bn_status reset() noexcept { return bn_estimator_reset(h_.get()); }
  std::size_t memory_size() const noexcept { return h_.memory_size(); }

 private:
  explicit Estimator(Handle<bn_estimator> h) : h_(std::move(h)) {}
  template <class Init>
  static Estimator make(std::uint32_t kind, const char* what, Init init) {
    return Estimator(Handle<bn_estimator>::make(bn_estimator_size(kind), what, init));
  }
  Handle<bn_estimator> h_;
};

/// A controller (the exact orbit law, Deghat's law).
class Controller {
 public:
  static Controller exact_orbit(const bn_exact_orbit_config& c) {
    return Controller(Handle<bn_controller>::make(
        bn_controller_size(BN_CONTROLLER_EXACT_ORBIT), "bn_exact_orbit_init",
        [&](std::uint8_t* m, std::size_t n, bn_controller** h) {
          return bn_exact_orbit_init(m, n, &c, h);
        }));
  }
  static Controller deghat(const bn_gains& g) {
    return Controller(Handle<bn_controller>::make(
        bn_controller_size(BN_CONTROLLER_DEGHAT), "bn_deghat_controller_init",
        [&](std::uint8_t* m, std::size_t n, bn_controller** h) {
          return bn_deghat_controller_init(m, n, &g, h);
        }));
  }
  /// One command; never throws. `velocity` is NaN on an error.
  bn_status step(std::uint32_t k, bn_vec2 bearing, const bn_estimate& estimate,
                 bn_vec2& velocity) noexcept {
    return bn_controller_step(h_.get(), k, bearing, &estimate, &velocity);
  }
  bn_status reset() noexcept { return bn_controller_reset(h_.get()); }

 private:
  explicit Controller(Handle<bn_controller> h) : h_(std::move(h)) {}
  Handle<bn_controller> h_;
};

/// A method: an estimator and a controller stepped together.
class Method {
 public:
  static Method bearing_nav(const bn_nh_ekf_config& e, const bn_exact_orbit_config& c) {
    return Method(Handle<bn_method>::make(
        bn_method_size(BN_METHOD_BEARING_NAV), "bn_bearing_nav_init",
        [&](std::uint8_t* m, std::size_t n, bn_method** h) {
          return bn_bearing_nav_init(m, n, &e, &c, h);
        }));
  }
  /// One step; never throws. `estimate` and `velocity` are NaN on an error.
  bn_status step(std::uint32_t k, const bn_observation& observation, bn_estimate& estimate,
                 bn_vec2& velocity) noexcept {
    return bn_method_step(h_.get(), k, &observation, &estimate, &velocity);
  }
  bn_status reset() noexcept { return bn_method_reset(h_.get()); }

 private:
  explicit Method(Handle<bn_method> h) : h_(std::move(h)) {}
  Handle<bn_method> h_;
};

}  // namespace bearing_nav

#endif  // BEARING_NAV_HPP
