/*
 * bearing-nav's C ABI on a Cortex-M4F, under QEMU (mps2-an386): a C firmware
 * linked with the no_std staticlib of crates/bn-ffi replays the recorded
 * closed-loop trial of the Rust firmware (examples/firmware) through
 * bn_lstm_init/bn_estimator_step (the shipped LSTM, from the bytes of its
 * weights file) and bn_bearing_nav_init/bn_method_step (the nonholonomic EKF
 * with the exact orbit law). Each step prints, over semihosting,
 *
 *   step lstm_dx lstm_dy lstm_vx lstm_vy nh_ekf_dx nh_ekf_dy nh_ekf_vx nh_ekf_vy exact_orbit_ux exact_orbit_uy
 *
 * with every float as the hex of its bits; run.sh compares them with the
 * Rust firmware's columns of the same names, bit for bit. Lines starting
 * with `#` are comments: SysTick ticks per call (under QEMU -icount they
 * count instructions), memory sizes. No libc, no heap.
 *
 * SPDX-License-Identifier: MIT OR Apache-2.0
 */
#include <stddef.h>
#include <stdint.h>

#include "bearing_nav.h"
#include "fixture.h"

/* ---------------------------------------------------------------- semihosting */

static int semihost(int op, const void *arg) {
  register int r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

/* stdout: ":tt" opened for writing (SYS_OPEN), as the Rust firmware's
 * hprintln does, so that QEMU writes it to its standard output. */
static int console = -1;

static void put(const char *s) {
  if (console < 0) {
    const uintptr_t open_args[3] = {(uintptr_t)":tt", 4 /* "w" */, 3};
    console = semihost(0x01, open_args); /* SYS_OPEN */
  }
  size_t n = 0;
  while (s[n]) ++n;
  const uintptr_t write_args[3] = {(uintptr_t)console, (uintptr_t)s, n};
  semihost(0x05, write_args); /* SYS_WRITE */
}

static void __attribute__((noreturn)) finish(int ok) {
  /* SYS_EXIT: ADP_Stopped_ApplicationExit (QEMU exits 0) or
   * ADP_Stopped_RunTimeErrorUnknown (QEMU exits 1). */
  semihost(0x18, (const void *)(uintptr_t)(ok ? 0x20026u : 0x20023u));
  for (;;) {
  }
}

/* One output line, built on the stack. */
typedef struct {
  char buf[256];
  size_t len;
} line_t;

static void add(line_t *l, const char *s) {
  while (*s && l->len + 1 < sizeof l->buf) l->buf[l->len++] = *s++;
  l->buf[l->len] = '\0';
}

static void add_u32(line_t *l, uint32_t v) {
  char tmp[11];
  int n = 0;
  do {
    tmp[n++] = (char)('0' + v % 10);
    v /= 10;
  } while (v);
  char out[12];
  for (int i = 0; i < n; ++i) out[i] = tmp[n - 1 - i];
  out[n] = '\0';
  add(l, out);
}

static void add_hex(line_t *l, float f) {
  union {
    float f;
    uint32_t u;
  } b = {f};
  char out[10];
  out[0] = ' ';
  for (int i = 0; i < 8; ++i) out[1 + i] = "0123456789abcdef"[(b.u >> (28 - 4 * i)) & 0xf];
  out[9] = '\0';
  add(l, out);
}

static void __attribute__((noreturn)) fail(const char *what, bn_status s) {
  line_t l = {{0}, 0};
  add(&l, "error: ");
  add(&l, what);
  add(&l, ": ");
  add(&l, bn_status_name((int32_t)s));
  add(&l, "\n");
  put(l.buf);
  finish(0);
}

/* ---------------------------------------------------------------- SysTick */

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYSTICK_RELOAD 0x00FFFFFFu

typedef struct {
  uint64_t total;
  uint32_t count, min, max;
} ticks_t;

static void tick_add(ticks_t *t, uint32_t start, uint32_t end) {
  const uint32_t d = (start - end) & SYSTICK_RELOAD; /* SysTick counts down */
  t->total += d;
  t->count += 1;
  if (d < t->min) t->min = d;
  if (d > t->max) t->max = d;
}

static void tick_print(const ticks_t *t, const char *name) {
  if (t->count == 0) return;
  line_t l = {{0}, 0};
  add(&l, "# systick ");
  add(&l, name);
  add(&l, " updates=");
  add_u32(&l, t->count);
  add(&l, " mean=");
  add_u32(&l, (uint32_t)(t->total / t->count));
  add(&l, " min=");
  add_u32(&l, t->min);
  add(&l, " max=");
  add_u32(&l, t->max);
  add(&l, "\n");
  put(l.buf);
}

/* ---------------------------------------------------------------- the run */

/* The handles' memory: static, aligned to BN_ALIGN, checked against the
 * size queries at start-up. */
static uint8_t lstm_memory[96 * 1024] __attribute__((aligned(BN_ALIGN)));
static uint8_t method_memory[16 * 1024] __attribute__((aligned(BN_ALIGN)));

/* Prevents the compiler from moving work across the timer reads. */
#define BARRIER() __asm__ volatile("" ::: "memory")

int main(void) {
  SYST_RVR = SYSTICK_RELOAD;
  SYST_CVR = 0;
  SYST_CSR = 0x5; /* enabled, core clock, no interrupt */

  if (bn_abi_version() != BN_ABI_VERSION) fail("ABI version", BN_ERR_INTERNAL);
  const bn_vec2 held = {HELD_POSITION[0], HELD_POSITION[1]};

  bn_lstm_info info;
  bn_status s = bn_lstm_query(WEIGHTS, BN_WEIGHTS_LEN, &info);
  if (s != BN_OK) fail("bn_lstm_query", s);
  size_t lstm_size = 0;
  s = bn_lstm_size(WEIGHTS, BN_WEIGHTS_LEN, &lstm_size);
  if (s != BN_OK) fail("bn_lstm_size", s);
  if (lstm_size > sizeof lstm_memory) fail("LSTM memory (lstm_memory too small)", BN_ERR_MEMORY_TOO_SMALL);
  if (bn_method_size(BN_METHOD_BEARING_NAV) > sizeof method_memory)
    fail("bearing-nav memory (method_memory too small)", BN_ERR_MEMORY_TOO_SMALL);
  bn_estimator *lstm = 0;
  s = bn_lstm_init(lstm_memory, sizeof lstm_memory, WEIGHTS, BN_WEIGHTS_LEN, held, &lstm);
  if (s != BN_OK) fail("bn_lstm_init", s);

  /* The Rust firmware's configuration: the plain defaults, the trial's
   * held position as the prior. */
  bn_nh_ekf_config nh = bn_nh_ekf_config_default();
  nh.initial_position = held;
  const bn_exact_orbit_config law = bn_exact_orbit_config_default();
  bn_method *method = 0;
  s = bn_bearing_nav_init(method_memory, sizeof method_memory, &nh, &law, &method);
  if (s != BN_OK) fail("bn_bearing_nav_init", s);

  {
    line_t l = {{0}, 0};
    add(&l, "# bn-firmware-c: bn-ffi ");
    add(&l, bn_version());
    add(&l, ", LSTM memory ");
    add_u32(&l, (uint32_t)lstm_size);
    add(&l, " B, bearing-nav memory ");
    add_u32(&l, (uint32_t)bn_method_size(BN_METHOD_BEARING_NAV));
    add(&l, " B, ");
    add_u32(&l, BN_STEPS);
    add(&l, " observations\n");
    put(l.buf);
  }
  put("# step lstm_dx lstm_dy lstm_vx lstm_vy nh_ekf_dx nh_ekf_dy nh_ekf_vx nh_ekf_vy "
      "exact_orbit_ux exact_orbit_uy\n");

  ticks_t t_lstm = {0, 0, UINT32_MAX, 0}, t_filling = {0, 0, UINT32_MAX, 0};
  ticks_t t_method = {0, 0, UINT32_MAX, 0};
  /* Timed apart while the window fills (as the Rust firmware does). */
  const uint32_t horizon = info.horizon;
  for (uint32_t k = 0; k < BN_STEPS; ++k) {
    const float *o = OBSERVATIONS[k];
    const bn_observation obs = {{o[0], o[1]}, {o[2], o[3]}, {o[4], o[5]}};
    bn_estimate l, e;
    bn_vec2 u;
    BARRIER();
    uint32_t start = SYST_CVR;
    BARRIER();
    const bn_status sl = bn_estimator_step(lstm, &obs, &l);
    BARRIER();
    uint32_t end = SYST_CVR;
    BARRIER();
    tick_add(k + 1 >= horizon ? &t_lstm : &t_filling, start, end);
    start = SYST_CVR;
    BARRIER();
    const bn_status sm = bn_method_step(method, k, &obs, &e, &u);
    BARRIER();
    end = SYST_CVR;
    BARRIER();
    tick_add(&t_method, start, end);
    /* A failed step is NaN in the output, as the Rust firmware's update(). */
    (void)sl;
    (void)sm;

    line_t line = {{0}, 0};
    add_u32(&line, k);
    add_hex(&line, l.relative_position.x);
    add_hex(&line, l.relative_position.y);
    add_hex(&line, l.target_velocity.x);
    add_hex(&line, l.target_velocity.y);
    add_hex(&line, e.relative_position.x);
    add_hex(&line, e.relative_position.y);
    add_hex(&line, e.target_velocity.x);
    add_hex(&line, e.target_velocity.y);
    add_hex(&line, u.x);
    add_hex(&line, u.y);
    add(&line, "\n");
    put(line.buf);
  }
  tick_print(&t_lstm, "lstm");
  tick_print(&t_filling, "lstm_filling");
  tick_print(&t_method, "bearing_nav");
  finish(1);
}

/* ---------------------------------------------------------------- start-up */

extern uint32_t _data_start, _data_end, _data_load, _bss_start, _bss_end, _stack_top;

void reset_handler(void) {
  uint32_t *src = &_data_load, *dst = &_data_start;
  while (dst < &_data_end) *dst++ = *src++;
  for (dst = &_bss_start; dst < &_bss_end;) *dst++ = 0;
  /* The FPU: full access to CP10 and CP11. */
  *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
  __asm__ volatile("dsb\n\tisb" ::: "memory");
  main();
  finish(0);
}

static void fault_handler(void) {
  put("hard fault\n");
  finish(0);
}

/* The vector table: the initial stack pointer, reset, then the faults. */
__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(&_stack_top), reset_handler, fault_handler, fault_handler,
    fault_handler,                 fault_handler, fault_handler, 0,
    0,                             0,             0,             fault_handler,
    fault_handler,                 0,             fault_handler, fault_handler,
};
