/* Fuzz twip_loop_step on the host (built with ASan and UBSan by firmware.mk): sensor frames good and bad
 * (NaN, +-Inf, huge, denormal, negative ranges, dropouts, a stuck or saturated gyro, counters that wrap or
 * jump), each estimator set and law in turn. Fails (exit 1) on a duty that is not finite or beyond +-1, on
 * a bad frame (a value the loop must refuse) that raises no flag, or when the loop has not recovered (no
 * flag but "saturated" within RECOVERY periods) once good frames return; the sanitizers abort on their own
 * reports. Usage: twip-fuzz-loop FRAMES */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "twip_loop.h"

#define LAW(name) &TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FN)(name)
static const twip_ctrl_law_t *const laws[] = {
  LAW(control_p_d_law), LAW(control_p_b_law), LAW(control_s_d_law), LAW(control_s_b_law),
  LAW(control_2s_d_law), LAW(control_2s_b_law), LAW(control_l_d_law), LAW(control_l_b_law),
};
#define N_LAWS (sizeof laws / sizeof laws[0])
#define RECOVERY 2000u /* periods of good frames after a bad burst within which the flags must clear */
#define BLOCK 10000L   /* frames of one law and estimator set: bursts in the first part, good frames after */

static uint64_t rng = 0x2545F4914F6CDD1Du;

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

static float special(void)
{
  static const float values[] = {NAN, INFINITY, -INFINITY, FLT_MAX, -FLT_MAX, 1e30f, -1e30f, 1e-40f, -1e-40f, 0.0f,
                                 -0.0f, 1e4f, -1e4f, -1.0f};
  if (next() % 4u == 0u) {
    uint32_t bits = next();
    float value;
    memcpy(&value, &bits, sizeof value);
    return value;
  }
  return values[next() % (sizeof values / sizeof values[0])];
}

/* The loop's settings: unit gains at the laws' forms, the shipped sensors' geometry. */
static void settings(twip_loop_config_t *c, float *gains, int law, int estimators)
{
  memset(c, 0, sizeof *c);
  for (int i = 0; i < TWIP_CTRL_NK; ++i) {
    gains[i] = 1.0f;
  }
  gains[0] = 0.001f;
  static const int form_slots[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_SLOTS;
  static const float form_values[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_VALUES;
  for (int i = 0; i < TWIP_CTRL_NFORMS; ++i) {
    gains[form_slots[i]] = form_values[i];
  }
  gains[TWIP_LOOP_K_STALL_TORQUE] = 0.834f; /* the loop's motor (stall_torque, no_load_speed below) */
  gains[TWIP_LOOP_K_DAMPING] = 0.834f / 55.5f;
  c->controller.law = laws[law];
  c->controller.gains = gains;
  c->controller.torque_limit = 0.834f;
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    c->controller.measurement_limit[i] = i == TWIP_CTRL_X_THETA ? 1.5707964f : 1e4f;
  }
  c->controller.saturation_periods = 1000u;
  c->estimators = (twip_loop_estimators_t)estimators;
  static const float anchors[12] = {-6, -6, 2, -6, 6, 2.1f, 6, 6, 1.9f, 6, -6, 2};
  memcpy(c->anchors, anchors, sizeof anchors);
  c->tag[0] = 0.15f, c->tag[1] = 0.04f;
  c->wheels[0] = 0.04f, c->wheels[1] = 0.17f;
  c->complementary_k[0] = 0.318f, c->complementary_k[1] = 0.001f;
  const float kalman[4] = {0.001f, 7.6e-9f, 2.7e-9f, 0.0025f};
  memcpy(c->kalman_k, kalman, sizeof kalman);
  c->odometry_k[0] = 1200.0f, c->odometry_k[1] = 0.001f, c->odometry_k[2] = 0.01f;
  const float ekf[9] = {0.001f, 1e-4f, 0.04f, 1e-5f, 0.2f, 1e-3f, 0.0025f, 1e-4f, 6.635f};
  memcpy(c->ekf_k, ekf, sizeof ekf);
  c->gate[0] = 0.0025f, c->gate[1] = 6.635f;
  c->tilt_p0[0] = 1e-4f, c->tilt_p0[2] = 3e-6f;
  for (int i = 0; i < 4; ++i) {
    c->ekf_p0[i] = 1e-4f;
  }
  c->counter_bits = 16u;
  c->range_max = 50.0f;
  c->gyro_range = 4.3633f;
  c->accel_range = 19.6133f;
  c->stuck_samples = 50u;
  c->max_counts_per_period = 600u;
  c->stall_torque = 0.834f;
  c->no_load_speed = 55.5f;
}

/* A good frame of the vehicle at rest and upright at the origin, heading 0. */
static void good_frame(twip_loop_frame_t *f, uint32_t period)
{
  static const float ranges[4] = {8.6533f, 8.6600f, 8.6464f, 8.6533f};
  for (int i = 0; i < 4; ++i) {
    f->ranges[i] = ranges[i] + uniform(0.02f);
  }
  f->uwb_new = period % 100u == 0u;
  for (int i = 0; i < 3; ++i) {
    f->gyro[i] = uniform(0.002f);
    f->accel[i] = uniform(0.05f);
  }
  f->accel[2] += 9.8f;
  f->imu_new = 1u;
  f->counts[0] = f->counts[1] = 60000u; /* near the wrap of a 16-bit counter */
}

int main(int argc, char **argv)
{
  const long frames = argc > 1 ? atol(argv[1]) : 1000000L;
  static twip_loop_t loop;
  twip_loop_config_t config;
  float gains[TWIP_CTRL_NK];
  const twip_ctrl_reference_t reference = {{0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f}};
  long bad = 0, unflagged = 0, stuck_recovery = 0, flagged = 0, recoveries = 0;
  uint32_t since_bad = 0u, period = 0u;
  int burst = 0;
  for (long n = 0; n < frames; ++n, ++period) {
    if (n % BLOCK == 0) { /* another law and estimator set, from rest (every pair within 24 blocks) */
      const int law = (int)((n / BLOCK) % (long)N_LAWS), estimators = 1 + (int)((n / BLOCK) % 3);
      settings(&config, gains, law, estimators);
      if (twip_loop_init(&loop, &config) != TWIP_CTRL_OK) {
        fprintf(stderr, "twip-fuzz-loop: init refused valid settings\n");
        return 2;
      }
      period = 0u;
      since_bad = RECOVERY; /* a fresh loop is recovered */
    }
    twip_loop_frame_t f;
    good_frame(&f, period);
    if (burst == 0 && period < (uint32_t)(BLOCK - 2 * (long)RECOVERY) && next() % 500u == 0u) {
      burst = 1 + (int)(next() % 200u); /* a burst of bad frames */
    }
    int must_flag = 0;
    if (burst > 0) {
      burst--;
      since_bad = 0u;
      switch (next() % 7u) {
      case 0: { /* flagged unless the value is a plausible range (a denormal or random bits can be) */
        const uint32_t i = next() % 4u;
        f.ranges[i] = special();
        f.uwb_new = 1u;
        must_flag = !(isfinite(f.ranges[i]) && f.ranges[i] > 0.0f && f.ranges[i] <= config.range_max);
        break;
      }
      case 1: f.gyro[next() % 3u] = special(); break;
      case 2: f.accel[next() % 3u] = special(); break;
      case 3: f.counts[next() % 2u] = next(); break; /* a jump, or a plausible step */
      case 4: f.gyro[1] = 10.0f; must_flag = 1; break; /* beyond the full scale: saturated */
      case 5: f.gyro[0] = f.gyro[1] = f.gyro[2] = 0.125f; break; /* stuck */
      default: f.ranges[next() % 4u] += 0.5f + 5.0f * (float)(next() % 100u) / 100.0f; f.uwb_new = 1u; break;
      }
      for (int i = 0; i < 3; ++i) { /* a gyro axis not finite or at its full scale */
        must_flag |= !isfinite(f.gyro[i]) || fabsf(f.gyro[i]) >= config.gyro_range;
      }
    } else {
      since_bad++;
    }
    twip_loop_output_t out;
    twip_loop_step(&loop, &f, &reference, &out);
    for (int i = 0; i < TWIP_CTRL_NU; ++i) {
      if (!isfinite(out.duty[i]) || fabsf(out.duty[i]) > 1.0f) {
        if (bad++ < 5) {
          fprintf(stderr, "twip-fuzz-loop: frame %ld: duty[%d] = %g\n", n, i, (double)out.duty[i]);
        }
      }
    }
    flagged += out.faults != 0u;
    if (must_flag && out.faults == 0u && unflagged++ < 5) {
      fprintf(stderr, "twip-fuzz-loop: frame %ld: a bad frame without a flag\n", n);
    }
    recoveries += since_bad == RECOVERY;
    if (since_bad == RECOVERY && (out.faults & ~(uint32_t)TWIP_CTRL_SATURATED & ~(uint32_t)TWIP_CTRL_STATE_AT_BOUND)) {
      if (stuck_recovery++ < 5) {
        fprintf(stderr, "twip-fuzz-loop: frame %ld: flags %#x %u periods after the last bad frame\n", n,
                (unsigned)out.faults, RECOVERY);
      }
    }
  }
  printf("twip-fuzz-loop: %ld frames, %ld flagged, %ld bad duties, %ld bad frames unflagged, %ld of %ld recoveries"
         " failed\n", frames, flagged, bad, unflagged, stuck_recovery, recoveries);
  return (bad || unflagged || stuck_recovery) ? 1 : 0;
}
