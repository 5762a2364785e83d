/*
 * bearing_nav.h: the C ABI of bearing-nav's estimators and controllers.
 *
 * Generated from crates/bn-ffi by cbindgen; do not edit. Link with the
 * staticlib libbn_ffi.a (cargo build --release -p bn-ffi; on a host also
 * -lpthread -ldl -lm) or the shared library. docs/c-api.md is the guide:
 * memory, threads, units and frames, timing, errors, a 50 Hz loop.
 *
 * SPDX-License-Identifier: MIT OR Apache-2.0
 */

#ifndef BEARING_NAV_H
#define BEARING_NAV_H

#include <stdint.h>
#include <stddef.h>

/**
 * The discretisation-exact orbit law (`[controllers.exact-orbit]`).
 */
#define BN_CONTROLLER_EXACT_ORBIT 1

/**
 * Deghat 2014's law `k_r (‖d̂‖ − d*) φ + k_t φ̄` (`[controllers.deghat]`).
 */
#define BN_CONTROLLER_DEGHAT 2

/**
 * `bn_exact_orbit_config.steer`: steer by the estimate's direction
 * `d̂ / ‖d̂‖` (the default), falling back to the bearing where `d̂` is zero.
 * A missing (NaN) bearing is then no problem.
 */
#define BN_STEER_ESTIMATE 0

/**
 * `bn_exact_orbit_config.steer`: steer by the measured bearing.
 */
#define BN_STEER_BEARING 1

/**
 * Deghat 2014's position observer (`[estimators.deghat]`).
 */
#define BN_ESTIMATOR_DEGHAT 1

/**
 * Sui 2024's position and velocity observer (`[estimators.sui]`).
 */
#define BN_ESTIMATOR_SUI 2

/**
 * The extended Kalman filter, constant-velocity model (`[estimators.ekf]`).
 */
#define BN_ESTIMATOR_EKF 3

/**
 * The model-matched nonholonomic EKF, bearing-nav's estimator
 * (`[estimators.nh-ekf]`).
 */
#define BN_ESTIMATOR_NH_EKF 4

/**
 * The paper's windowed LSTM: its size depends on the weights, see
 * `bn_lstm_size`.
 */
#define BN_ESTIMATOR_LSTM 5

/**
 * The alignment, in bytes, of the memory every `*_init` function takes
 * (and so of every handle).
 */
#define BN_ALIGN 16

/**
 * bearing-nav: the model-matched nonholonomic EKF with the discretisation-
 * exact orbit law.
 */
#define BN_METHOD_BEARING_NAV 1

/**
 * The ABI version this header describes. It changes whenever a function's
 * signature, a struct's layout or a constant's meaning changes; compare it
 * with [`bn_abi_version`] at start-up.
 */
#define BN_ABI_VERSION 1

/**
 * What a call returns: `BN_OK` (0) or the reason it failed. On a failure
 * the call's float outputs are NaN and its sizes, kinds and handles 0 or
 * null (an output pointer that is itself null is not written), except that
 * `bn_method_step` keeps the estimate when only the controller failed.
 */
typedef enum bn_status {
  /**
   * Success.
   */
  BN_OK = 0,
  /**
   * A required pointer argument is null.
   */
  BN_ERR_NULL_POINTER = 1,
  /**
   * The memory given to an `*_init` function is smaller than its
   * `bn_*_size()` query says.
   */
  BN_ERR_MEMORY_TOO_SMALL = 2,
  /**
   * Memory or a handle is not aligned to `BN_ALIGN` bytes.
   */
  BN_ERR_MISALIGNED = 3,
  /**
   * A configuration value is out of range (not finite, not positive, an
   * unknown option, a latency above the maximum).
   */
  BN_ERR_BAD_PARAMETER = 4,
  /**
   * The weights bytes are not a valid bearing-nav LSTM file (framing,
   * metadata, a tensor's presence, dtype, shape or finiteness).
   */
  BN_ERR_BAD_WEIGHTS = 5,
  /**
   * The step could not produce a result: a filter lost its covariance's
   * positive definiteness, or a command overflowed.
   */
  BN_ERR_STEP_FAILED = 6,
  /**
   * An input the step needs is not finite: the agent position, an
   * estimate given to a controller, or a missing bearing given to a law
   * that steers by it (Deghat's, the exact orbit law with
   * `BN_STEER_BEARING`). An estimator takes a non-finite bearing as "no
   * measurement this step", which is not an error.
   */
  BN_ERR_NON_FINITE_INPUT = 7,
  /**
   * The handle's header is not that of this kind of object: zeroed or
   * reused memory, a handle whose `*_init` failed, an estimator passed
   * where a controller is expected. A best-effort check of the first 8
   * bytes: a pointer to memory you do not own is not caught (reading it
   * is already undefined behaviour in C).
   */
  BN_ERR_BAD_HANDLE = 8,
  /**
   * A panic inside the library was caught (none is known; please report
   * it). The handle must be initialised again.
   */
  BN_ERR_INTERNAL = 9,
} bn_status;

/**
 * A controller handle (opaque), in memory the caller provided.
 */
typedef struct bn_controller bn_controller;

/**
 * An estimator handle (opaque), in memory the caller provided.
 */
typedef struct bn_estimator bn_estimator;

/**
 * A method handle (opaque), in memory the caller provided.
 */
typedef struct bn_method bn_method;

/**
 * The circumnavigation gains.
 */
typedef struct bn_gains {
  /**
   * Tangential gain `k_t` (m/s): the orbit speed. Default 60.
   */
  float k_t;
  /**
   * Radial gain `k_r` (1/s). Default 10.
   */
  float k_r;
  /**
   * Desired orbit radius `d*` (m). Default 10.
   */
  float d_star;
} bn_gains;

/**
 * The exact orbit law's parameters.
 */
typedef struct bn_exact_orbit_config {
  /**
   * The gains. Default the paper's (60, 10, 10).
   */
  struct bn_gains gains;
  /**
   * Control period (s). Default 0.02.
   */
  float dt;
  /**
   * `BN_STEER_ESTIMATE` (default) or `BN_STEER_BEARING`.
   */
  uint32_t steer;
} bn_exact_orbit_config;

/**
 * A 2-D vector (x, y) in the world frame.
 */
typedef struct bn_vec2 {
  /**
   * x component.
   */
  float x;
  /**
   * y component.
   */
  float y;
} bn_vec2;
/**
 * Both components NaN: "no value".
 */
#define bn_vec2_NAN (bn_vec2){ .x = f32_NAN, .y = f32_NAN }

/**
 * An estimate of the target relative to the agent.
 */
typedef struct bn_estimate {
  /**
   * Estimated agent-to-target vector `p̂_T − p_A` (m).
   */
  struct bn_vec2 relative_position;
  /**
   * Estimated target velocity in the world frame (m/s).
   */
  struct bn_vec2 target_velocity;
  /**
   * 1 if `covariance` holds the estimator's covariance (the Bayesian
   * filters), 0 if it has none (Deghat, Sui, the LSTM; then
   * `covariance` is NaN).
   */
  uint8_t has_covariance;
  /**
   * The covariance of `[d̂_x, d̂_y, v̂_x, v̂_y]` (m², m²/s, m²/s²),
   * row-major 4 × 4 (it is symmetric).
   */
  float covariance[16];
} bn_estimate;

/**
 * Deghat 2014's parameters.
 */
typedef struct bn_deghat_config {
  /**
   * Control period (s). Default 0.02.
   */
  float dt;
  /**
   * Observer gain. Default 12.
   */
  float gain;
  /**
   * Initial target position estimate `p̂_T(0)` (m). Default (0, 0).
   */
  struct bn_vec2 initial_position;
} bn_deghat_config;

/**
 * Sui 2024's parameters.
 */
typedef struct bn_sui_config {
  /**
   * Control period (s). Default 0.02.
   */
  float dt;
  /**
   * Position gain `k_p`. Default 12.
   */
  float position_gain;
  /**
   * Velocity gain `k_v`. Default 6.
   */
  float velocity_gain;
  /**
   * Initial target position estimate `p̂_T(0)` (m); `v̂_T(0) = 0`.
   * Default (0, 0).
   */
  struct bn_vec2 initial_position;
} bn_sui_config;

/**
 * The constant-velocity EKF's parameters.
 */
typedef struct bn_ekf_config {
  /**
   * Control period (s). Default 0.02.
   */
  float dt;
  /**
   * White-acceleration density of the target model (m²/s³). Default 10.
   */
  float accel_psd;
  /**
   * Bearing noise standard deviation (rad). Default 0.01.
   */
  float bearing_std;
  /**
   * Prior target position (m). Default (0, 0).
   */
  struct bn_vec2 initial_position;
  /**
   * Prior target velocity (m/s). Default (0, 0).
   */
  struct bn_vec2 initial_velocity;
  /**
   * Prior spread of each position component (m). Default 5.
   */
  float position_std;
  /**
   * Prior spread of each velocity component (m/s). Default 5.
   */
  float velocity_std;
  /**
   * Outlier gate on the normalised innovation squared. Default 30.
   */
  float innovation_gate;
  /**
   * Steps by which each bearing arrives late (0 to 31). Default 0.
   */
  uint32_t latency_steps;
} bn_ekf_config;

/**
 * The nonholonomic EKF's parameters (see `NonholonomicParams` in
 * `bn-estimators` for each one's meaning). The defaults are the library's
 * plain defaults; bearing-nav's `nh-ekf` method in the simulator takes
 * the limits and the bearing noise from its scenario instead.
 */
typedef struct bn_nh_ekf_config {
  /**
   * Control period (s). Default 0.02.
   */
  float dt;
  /**
   * Bearing noise standard deviation (rad). Default 0.01.
   */
  float bearing_std;
  /**
   * Outlier gate on the normalised innovation squared. Default 30.
   */
  float innovation_gate;
  /**
   * Prior target position (m). Default (0, 0).
   */
  struct bn_vec2 initial_position;
  /**
   * Prior position spread (m). Default 5.
   */
  float position_std;
  /**
   * Prior velocity spread (m/s). Default 5.
   */
  float velocity_std;
  /**
   * Prior yaw-rate spread (rad/s). Default 0.5.
   */
  float yaw_rate_std;
  /**
   * Prior linear-acceleration spread (m/s²). Default 3.
   */
  float accel_std;
  /**
   * Prior angular-acceleration spread (rad/s²). Default 1.
   */
  float angular_accel_std;
  /**
   * Random-walk density of the linear acceleration (m²/s⁵). Default 5.6.
   */
  float accel_psd;
  /**
   * Random-walk density of the angular acceleration (rad²/s⁵). Default 0.55.
   */
  float angular_accel_psd;
  /**
   * White-noise density on the yaw rate (rad²/s³). Default 0.7.
   */
  float yaw_rate_psd;
  /**
   * White-acceleration density of the `[p, v]` block (m²/s³). Default 1.
   */
  float velocity_psd;
  /**
   * The target's largest speed (m/s). Default 20.
   */
  float max_speed;
  /**
   * The target's largest yaw rate (rad/s). Default π/2.
   */
  float max_yaw_rate;
  /**
   * The target's largest linear acceleration (m/s²). Default 5.
   */
  float max_accel;
  /**
   * The target's largest angular acceleration (rad/s²). Default π/2.
   */
  float max_angular_accel;
  /**
   * Steps by which each bearing arrives late (0 to 31). Default 0.
   */
  uint32_t latency_steps;
  /**
   * Consecutive gated bearings after which the track re-initialises
   * (0: never). Default 10.
   */
  uint32_t gate_patience;
} bn_nh_ekf_config;

/**
 * One step's measurements (see `Observation` in `bn-estimators`).
 */
typedef struct bn_observation {
  /**
   * Unit vector from the agent to the target, measured at this step
   * (`bn_bearing_from_angle` makes one from an angle). NaN components
   * mean "no measurement this step": the estimator predicts only.
   */
  struct bn_vec2 bearing;
  /**
   * The velocity the agent applied over the previous step (m/s; zero at
   * the first step).
   */
  struct bn_vec2 agent_velocity;
  /**
   * The agent's position at this step (m).
   */
  struct bn_vec2 agent_position;
} bn_observation;

/**
 * What a weights file says about its model (`bn_lstm_query`); all zeros
 * on an error.
 */
typedef struct bn_lstm_info {
  /**
   * Hidden size `H` of the LSTM layer.
   */
  uint32_t hidden_size;
  /**
   * Window length `l` (observations): the network runs once the window
   * is full (or from the first step for a model trained on partial
   * windows); until then the estimate is the held initial position.
   */
  uint32_t horizon;
  /**
   * The control period the model was trained for (s): step it at this
   * period.
   */
  float dt;
  /**
   * The tangential gain `k_t` the model was trained with (m/s).
   */
  float k_t;
  /**
   * The radial gain `k_r` the model was trained with (1/s).
   */
  float k_r;
  /**
   * The orbit radius `d*` the model was trained for (m).
   */
  float d_star;
} bn_lstm_info;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

/**
 * The paper's gains: `k_t = 60`, `k_r = 10`, `d* = 10`.
 */
struct bn_gains bn_gains_default(void);

/**
 * The exact orbit law's defaults (see each field).
 */
struct bn_exact_orbit_config bn_exact_orbit_config_default(void);

/**
 * The bytes of memory (aligned to `BN_ALIGN`) a controller of kind `kind`
 * (`BN_CONTROLLER_*`) needs; 0 for an unknown kind.
 */
size_t bn_controller_size(uint32_t kind);

/**
 * Initialises the exact orbit law in `mem` (`size` bytes, at least
 * `bn_controller_size(BN_CONTROLLER_EXACT_ORBIT)`, aligned to `BN_ALIGN`)
 * and writes its handle to `*out` (null on an error).
 *
 * # Safety
 * `mem` must be valid for `size` writable bytes and stay valid, and not be
 * used otherwise, while the handle is used; `config` and `out` must be null
 * or valid for one read and one write.
 */
enum bn_status bn_exact_orbit_init(uint8_t *mem,
                                   size_t size,
                                   const struct bn_exact_orbit_config *config,
                                   struct bn_controller **out);

/**
 * Initialises Deghat 2014's law with the gains `*gains`; as
 * [`bn_exact_orbit_init`].
 *
 * # Safety
 * As [`bn_exact_orbit_init`].
 */
enum bn_status bn_deghat_controller_init(uint8_t *mem,
                                         size_t size,
                                         const struct bn_gains *gains,
                                         struct bn_controller **out);

/**
 * Writes to `*velocity` the velocity command `u(k)` (m/s) of the
 * controller `controller` for step `step` (0 at the first), the bearing
 * `bearing` measured at that step and the estimate `*estimate` that
 * applies at it (NaN on an error). A non-finite estimate gives
 * `BN_ERR_NON_FINITE_INPUT`; so does a non-finite bearing for a law that
 * steers by it (it is fine for the exact orbit law steering by the
 * estimate, the default). `velocity` must not overlap `estimate` or the
 * handle's memory.
 *
 * # Safety
 * `controller` must be null or a handle from an `*_init` function whose
 * memory is still valid, used by no other thread during the call;
 * `estimate` and `velocity` null or valid for one read and one write.
 */
enum bn_status bn_controller_step(struct bn_controller *controller,
                                  uint32_t step,
                                  struct bn_vec2 bearing,
                                  const struct bn_estimate *estimate,
                                  struct bn_vec2 *velocity);

/**
 * Returns the controller to its state just after `*_init`.
 *
 * # Safety
 * As [`bn_controller_step`]'s `controller`.
 */
enum bn_status bn_controller_reset(struct bn_controller *controller);

/**
 * Deghat 2014's defaults (see each field).
 */
struct bn_deghat_config bn_deghat_config_default(void);

/**
 * Sui 2024's defaults (see each field).
 */
struct bn_sui_config bn_sui_config_default(void);

/**
 * The EKF's defaults (see each field).
 */
struct bn_ekf_config bn_ekf_config_default(void);

/**
 * The nonholonomic EKF's defaults (see each field).
 */
struct bn_nh_ekf_config bn_nh_ekf_config_default(void);

/**
 * The bytes of memory (aligned to `BN_ALIGN`) an estimator of kind `kind`
 * (`BN_ESTIMATOR_*`) needs; 0 for an unknown kind and for
 * `BN_ESTIMATOR_LSTM`, whose size depends on its weights (`bn_lstm_size`).
 */
size_t bn_estimator_size(uint32_t kind);

/**
 * Initialises a Deghat 2014 observer in `mem` (`size` bytes, at least
 * `bn_estimator_size(BN_ESTIMATOR_DEGHAT)`, aligned to `BN_ALIGN`) and
 * writes its handle to `*out` (null on an error).
 *
 * # Safety
 * `mem` must be valid for `size` writable bytes and stay valid, and not be
 * used otherwise, while the handle is used; `config` and `out` must be null
 * or valid for one read and one write.
 */
enum bn_status bn_deghat_init(uint8_t *mem,
                              size_t size,
                              const struct bn_deghat_config *config,
                              struct bn_estimator **out);

/**
 * Initialises a Sui 2024 observer; as [`bn_deghat_init`].
 *
 * # Safety
 * As [`bn_deghat_init`].
 */
enum bn_status bn_sui_init(uint8_t *mem,
                           size_t size,
                           const struct bn_sui_config *config,
                           struct bn_estimator **out);

/**
 * Initialises the constant-velocity EKF; as [`bn_deghat_init`].
 *
 * # Safety
 * As [`bn_deghat_init`].
 */
enum bn_status bn_ekf_init(uint8_t *mem,
                           size_t size,
                           const struct bn_ekf_config *config,
                           struct bn_estimator **out);

/**
 * Initialises the nonholonomic EKF (bearing-nav's estimator); as
 * [`bn_deghat_init`].
 *
 * # Safety
 * As [`bn_deghat_init`].
 */
enum bn_status bn_nh_ekf_init(uint8_t *mem,
                              size_t size,
                              const struct bn_nh_ekf_config *config,
                              struct bn_estimator **out);

/**
 * Steps the estimator `estimator` with the observation `*observation` of
 * this step and writes the estimate that applies at this step to
 * `*estimate` (all NaN on an error). A non-finite bearing means "no
 * measurement": the estimator predicts (`BN_OK`). A non-finite agent
 * position gives `BN_ERR_NON_FINITE_INPUT`; the estimator carries on at the
 * next finite one.
 *
 * # Safety
 * `estimator` must be null or a handle from an `*_init` function whose
 * memory is still valid, used by no other thread during the call;
 * `observation` and `estimate` null or valid for one read and one
 * (aligned) write; `estimate` must not overlap the handle's memory.
 */
enum bn_status bn_estimator_step(struct bn_estimator *estimator,
                                 const struct bn_observation *observation,
                                 struct bn_estimate *estimate);

/**
 * Returns the estimator to its state just after `*_init`.
 *
 * # Safety
 * As [`bn_estimator_step`]'s `estimator`.
 */
enum bn_status bn_estimator_reset(struct bn_estimator *estimator);

/**
 * The kind (`BN_ESTIMATOR_*`) of the estimator `estimator`, written to
 * `*kind`.
 *
 * # Safety
 * As [`bn_estimator_step`]'s `estimator`; `kind` null or valid for one
 * write.
 */
enum bn_status bn_estimator_kind(const struct bn_estimator *estimator, uint32_t *kind);

/**
 * Writes to `*info` what the weights file `weights` (`len` bytes) says
 * about its model: sizes, period and gains (zeros on an error). Only the
 * file's header and metadata are read.
 *
 * # Safety
 * `weights` null or valid for `len` reads; `info` null or valid for one
 * write.
 */
enum bn_status bn_lstm_query(const uint8_t *weights, size_t len, struct bn_lstm_info *info);

/**
 * Writes to `*size` the bytes of memory (aligned to `BN_ALIGN`) an LSTM
 * estimator for the weights file `weights` (`len` bytes) needs: the
 * decoded network, its window and scratch. For the shipped
 * `weights/lstm-h64.safetensors` (H = 64, l = 60) that is 76,368 bytes on
 * the Cortex-M4F (a little more on a 64-bit host).
 * Only the file's header and metadata are read; `bn_lstm_init` checks the
 * tensors.
 *
 * # Safety
 * `weights` null or valid for `len` reads; `size` null or valid for one
 * write.
 */
enum bn_status bn_lstm_size(const uint8_t *weights, size_t len, size_t *size);

/**
 * Initialises the paper's windowed LSTM from the weights file `weights`
 * (`len` bytes; decoded into `mem`, so the bytes may be freed afterwards)
 * in `mem` (`size` bytes, at least what `bn_lstm_size` says, aligned to
 * `BN_ALIGN`), with the initial target position estimate
 * `initial_position` (held until the window is full), and writes its
 * handle to `*out` (null on an error). The period, gains, window and
 * normalisation are the file's.
 *
 * # Safety
 * `mem` must be valid for `size` writable bytes and stay valid, and not be
 * used otherwise, while the handle is used; `weights` null or valid for
 * `len` reads; `out` null or valid for one write.
 */
enum bn_status bn_lstm_init(uint8_t *mem,
                            size_t size,
                            const uint8_t *weights,
                            size_t len,
                            struct bn_vec2 initial_position,
                            struct bn_estimator **out);

/**
 * The bytes of memory (aligned to `BN_ALIGN`) a method of kind `kind`
 * (`BN_METHOD_*`) needs; 0 for an unknown kind.
 */
size_t bn_method_size(uint32_t kind);

/**
 * Initialises bearing-nav (the nonholonomic EKF of `*estimator`, the exact
 * orbit law of `*controller`) in `mem` (`size` bytes, at least
 * `bn_method_size(BN_METHOD_BEARING_NAV)`, aligned to `BN_ALIGN`) and
 * writes its handle to `*out` (null on an error). The two periods must be
 * equal.
 *
 * # Safety
 * `mem` must be valid for `size` writable bytes and stay valid, and not be
 * used otherwise, while the handle is used; `estimator`, `controller` and
 * `out` must be null or valid for one read, one read and one write.
 */
enum bn_status bn_bearing_nav_init(uint8_t *mem,
                                   size_t size,
                                   const struct bn_nh_ekf_config *estimator,
                                   const struct bn_exact_orbit_config *controller,
                                   struct bn_method **out);

/**
 * One step of the method `method`: the estimator takes the observation
 * `*observation` of step `step` (0 at the first), the controller turns the
 * estimate into the command. Writes the estimate to `*estimate` and the
 * velocity command `u(k)` (m/s) to `*velocity` (NaN on an error; an
 * estimator error leaves both NaN, a controller error only the command). Apply the command over the
 * next period and pass it back as the next observation's
 * `agent_velocity`.
 *
 * # Safety
 * `method` must be null or a handle from `bn_bearing_nav_init` whose
 * memory is still valid, used by no other thread during the call;
 * `observation`, `estimate` and `velocity` null or valid for one read, one
 * (aligned) write and one (aligned) write; the outputs must not overlap
 * each other or the handle's memory.
 */
enum bn_status bn_method_step(struct bn_method *method,
                              uint32_t step,
                              const struct bn_observation *observation,
                              struct bn_estimate *estimate,
                              struct bn_vec2 *velocity);

/**
 * Returns the method to its state just after `*_init`.
 *
 * # Safety
 * As [`bn_method_step`]'s `method`.
 */
enum bn_status bn_method_reset(struct bn_method *method);

/**
 * The name of status code `code` (`"BN_ERR_NULL_POINTER"`), a static
 * NUL-terminated string; `"BN_UNKNOWN_STATUS"` for a code that is none.
 */
const char *bn_status_name(int32_t code);

/**
 * A sentence saying what status code `code` means, a static NUL-terminated
 * string.
 */
const char *bn_status_message(int32_t code);

/**
 * The unit bearing `(cos θ, sin θ)` of the angle `angle` (rad, from the
 * world x axis, counter-clockwise); NaN for a non-finite angle (no
 * measurement).
 */
struct bn_vec2 bn_bearing_from_angle(float angle);

/**
 * The ABI version of the linked library (`BN_ABI_VERSION` of the header it
 * was built with). A program built against another header must not call
 * the library.
 */
uint32_t bn_abi_version(void);

/**
 * The library's version (`"0.1.0"`), a static NUL-terminated string.
 */
const char *bn_version(void);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* BEARING_NAV_H */
