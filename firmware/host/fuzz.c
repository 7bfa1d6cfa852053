/* Fuzz twip_ctrl_step on the host (built with ASan and UBSan by firmware.mk): random and adversarial
 * measurements and references (NaN, +-Inf, huge, denormal, -0, realistic), every law, two settings
 * (the example's limits, and no range limit so that huge finite values reach the law). Fails (exit 1)
 * on a non-finite torque or one beyond the limit; the sanitizers abort on their own reports.
 * Usage: twip-fuzz STEPS [--raw]   (--raw: the bare law without the runtime's guard, which must fail) */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "twip_ctrl.h"

#define PASTE_(a, b) a##b
#define PASTE(a, b) PASTE_(a, b)
#define LAW(name) PASTE(TWIP_FUZZ_PREFIX, name)

static const twip_ctrl_law_t *const laws[] = {
  &LAW(control_p_d_law), &LAW(control_p_b_law), &LAW(control_s_d_law), &LAW(control_s_b_law),
  &LAW(control_2s_d_law), &LAW(control_2s_b_law), &LAW(control_stw_direct_law), &LAW(control_rasmc_direct_law),
  &LAW(control_l_d_law), &LAW(control_l_b_law), &LAW(control_lqr_direct_law),
};
#define N_LAWS (sizeof laws / sizeof laws[0])

static uint64_t rng = 0x9E3779B97F4A7C15u;

static uint32_t next(void)
{
  rng ^= rng << 13;
  rng ^= rng >> 7;
  rng ^= rng << 17;
  return (uint32_t)(rng >> 32);
}

static float uniform(float scale)
{
  return scale * ((float)(next() >> 8) * (2.0f / 16777216.0f) - 1.0f);
}

static float sample(float scale)
{
  static const float special[] = {NAN, INFINITY, -INFINITY, FLT_MAX, -FLT_MAX, 1e30f, -1e30f, 1e-40f,
                                  -1e-40f, FLT_MIN, 0.0f, -0.0f, 1e4f, -1e4f};
  uint32_t pick = next() % 16u;
  if (pick < 10u) {
    return uniform(scale);
  }
  if (pick == 10u) { /* any bit pattern: every class of float */
    uint32_t bits = next();
    float value;
    memcpy(&value, &bits, sizeof value);
    return value;
  }
  return special[next() % (sizeof special / sizeof special[0])];
}

int main(int argc, char **argv)
{
  long steps = argc > 1 ? atol(argv[1]) : 1000000L;
  int raw = argc > 2 && strcmp(argv[2], "--raw") == 0;
  float gains[TWIP_CTRL_NK];
  for (int i = 0; i < TWIP_CTRL_NK; ++i) {
    gains[i] = 1.0f;
  }
  gains[0] = 0.001f; /* dt */
  long bad = 0, guarded = 0, ran = 0;
  for (long n = 0; n < steps; ++n) {
    if (n % 1000 == 0) { /* a new controller every 1000 steps: fresh state, another law, other gains */
      gains[1 + (next() % (TWIP_CTRL_NK - 1))] = uniform(20.0f);
      static const int form_slots[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_SLOTS;   /* the forms the laws fix */
      static const float form_values[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_VALUES;
      for (int i = 0; i < TWIP_CTRL_NFORMS; ++i) {
        gains[form_slots[i]] = form_values[i];
      }
    }
    static twip_ctrl_t controller;
    if (n % 1000 == 0) {
      twip_ctrl_config_t config = {laws[(unsigned long)(n / 1000) % N_LAWS], gains, 1.0f, {0.0f}, 1000u};
      for (int i = 0; i < TWIP_CTRL_NX; ++i) {
        config.measurement_limit[i] = (n / 1000) % 2 ? INFINITY : (i == TWIP_CTRL_X_THETA ? 1.5707964f : 1e4f);
      }
      if (twip_ctrl_init(&controller, &config) != 0) {
        fprintf(stderr, "twip-fuzz: init rejected valid settings\n");
        return 2;
      }
    }
    twip_ctrl_measurement_t m;
    twip_ctrl_reference_t r;
    twip_ctrl_command_t command;
    int adversarial = next() % 4u == 0u;
    for (int i = 0; i < TWIP_CTRL_NX; ++i) {
      m.x[i] = adversarial ? sample(2.0f) : uniform(i == TWIP_CTRL_X_THETA ? 0.3f : 2.0f);
    }
    for (int i = 0; i < TWIP_CTRL_NR; ++i) {
      r.r[i] = adversarial ? sample(2.0f) : uniform(2.0f);
    }
    if (raw) {
      float c_next[TWIP_CTRL_NC];
      controller.law->step(m.x, r.r, controller.c, controller.g, command.tau, c_next);
      command.faults = 0u;
    } else {
      twip_ctrl_step(&controller, &m, &r, &command);
    }
    guarded += (command.faults & TWIP_CTRL_FAULTS) != 0u;
    ran += (command.faults & TWIP_CTRL_FAULTS) == 0u;
    for (int i = 0; i < TWIP_CTRL_NU; ++i) {
      if (!isfinite(command.tau[i]) || fabsf(command.tau[i]) > 1.0f) {
        if (bad++ < 5) {
          fprintf(stderr, "twip-fuzz: step %ld: tau[%d] = %g\n", n, i, (double)command.tau[i]);
        }
      }
    }
  }
  printf("twip-fuzz: %ld steps, %ld through the law, %ld stopped by the guard, %ld bad torques\n", steps, ran,
         guarded, bad);
  return bad ? 1 : 0;
}
