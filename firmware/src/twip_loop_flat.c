/* twip_loop_init from two flat arrays, for callers that cannot build the config struct: the host's
 * simulation (simulation/loop/loop_run.c, through ctypes) and the processor-in-the-loop harness (which
 * writes the arrays at symbols of the ELF). twip.simulation.loop.loop_run.LoopSettings writes them. */
#include <string.h>

#include "twip_loop.h"

/**
 * @brief twip_loop_init with the settings in flat arrays.
 * @param[out] S        instance
 * @param[in]  law      the generated law
 * @param[in]  reals    gains (TWIP_CTRL_NK), torque_limit, measurement_limit (NX), x0 (NX), anchors (12),
 *                      tag (2), wheels (2), complementary_k (2), kalman_k (4), odometry_k (3), ekf_k (9),
 *                      gate (2), tilt_p0 (3), ekf_p0 (4), range_max, gyro_range, accel_range, stall_torque,
 *                      no_load_speed, position_blend; the gains must outlive the call only (init copies
 *                      them)
 * @param[in]  integers [1] estimators, [2] saturation_periods, [3] counter_bits, [4] stuck_samples,
 *                      [5] max_counts_per_period ([0] is the caller's: which law)
 * @return twip_loop_init's status
 */
twip_ctrl_status_t twip_loop_init_flat(twip_loop_t *S, const twip_ctrl_law_t *law, const float *reals,
                                       const int32_t *integers)
{
  twip_loop_config_t c;
  memset(&c, 0, sizeof c);
  const float *v = reals;
  c.controller.law = law;
  c.controller.gains = v;
  v += TWIP_CTRL_NK;
  c.controller.torque_limit = *v++;
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    c.controller.measurement_limit[i] = *v++;
  }
  c.controller.saturation_periods = (uint32_t)integers[2];
  c.estimators = (twip_loop_estimators_t)integers[1];
#define TAKE(field, n)          \
  for (int i = 0; i < (n); ++i) { \
    c.field[i] = *v++;          \
  }
  TAKE(x0, TWIP_CTRL_NX)
  TAKE(anchors, 12)
  TAKE(tag, 2)
  TAKE(wheels, 2)
  TAKE(complementary_k, 2)
  TAKE(kalman_k, 4)
  TAKE(odometry_k, 3)
  TAKE(ekf_k, 9)
  TAKE(gate, 2)
  TAKE(tilt_p0, 3)
  TAKE(ekf_p0, 4)
#undef TAKE
  c.range_max = *v++;
  c.gyro_range = *v++;
  c.accel_range = *v++;
  c.stall_torque = *v++;
  c.no_load_speed = *v++;
  c.position_blend = *v++;
  c.counter_bits = (uint32_t)integers[3];
  c.stuck_samples = (uint32_t)integers[4];
  c.max_counts_per_period = (uint32_t)integers[5];
  return twip_loop_init(S, &c);
}
