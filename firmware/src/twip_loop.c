/* The loop from a sensor frame to motor duties: see twip_loop.h. */
#include "twip_loop.h"

#include <math.h>

#define LOOP_PI 3.14159265f

static int finite_all(const float *v, int n)
{
  int ok = 1;
  for (int i = 0; i < n; ++i) {
    ok &= isfinite(v[i]) ? 1 : 0;
  }
  return ok;
}

/* a wrapped to (-pi, pi] (up to rounding at the boundary): a - 2 pi n with n the nearest integer (adding
 * and subtracting 1.5 2^23) and 2 pi in two parts, the first with few bits so that n times it is exact
 * for |n| < 2^15; beyond that, and for NaN, a as it is (the controller's guard sees it). */
static float wrap_pi(float a)
{
  if (!(fabsf(a) <= 1.0e5f)) {
    return a;
  }
  const float n = (a * 0.159154943f + 12582912.0f) - 12582912.0f;
  return (a - n * 6.28125f) - n * 1.9353071795864769e-3f;
}

twip_ctrl_status_t twip_loop_init(twip_loop_t *S, const twip_loop_config_t *config)
{
  if (S == 0 || config == 0) {
    return TWIP_CTRL_ERROR_NULL;
  }
  const twip_loop_config_t *c = config;
  const int finite = finite_all(c->x0, TWIP_CTRL_NX) && finite_all(c->anchors, 12) && finite_all(c->tag, 2) &&
                     finite_all(c->wheels, 2) && finite_all(c->complementary_k, 2) && finite_all(c->kalman_k, 4) &&
                     finite_all(c->odometry_k, 3) && finite_all(c->ekf_k, 8) && !isnan(c->ekf_k[8]) &&
                     isfinite(c->gate[0]) && !isnan(c->gate[1]) && finite_all(c->tilt_p0, 3) &&
                     finite_all(c->ekf_p0, 4) && c->position_blend >= 0.0f && c->position_blend <= 1.0f;
  if (!finite || c->estimators < TWIP_LOOP_PAPER || c->estimators > TWIP_LOOP_KALMAN || c->counter_bits < 8u ||
      c->counter_bits > 32u || !(c->stall_torque > 0.0f) || !isfinite(c->stall_torque) ||
      !(c->no_load_speed > 0.0f) || !isfinite(c->no_load_speed) || !(c->range_max > 0.0f) ||
      !(c->gyro_range > 0.0f) || !(c->accel_range > 0.0f) || !(c->wheels[0] > 0.0f) || !(c->wheels[1] > 0.0f) ||
      !(c->odometry_k[0] > 0.0f) || !(c->odometry_k[1] > 0.0f)) { /* cpr, dt: the duty map divides by them */
    return TWIP_LOOP_ERROR_SETTINGS;
  }
  const twip_ctrl_status_t status = twip_ctrl_init(&S->controller, &c->controller);
  if (status != TWIP_CTRL_OK) {
    return status;
  }
  /* The law limits each torque to its motor's line -b w +- T_s, the torques a duty within +-1 gives, and
   * freezes its integrators there as at the torque limit: with the loop's motor that is the duty limit. */
  const float *k = c->controller.gains, damping = c->stall_torque / c->no_load_speed;
  if (!(fabsf(k[TWIP_LOOP_K_STALL_TORQUE] - c->stall_torque) <= 1e-6f * c->stall_torque) ||
      !(fabsf(k[TWIP_LOOP_K_DAMPING] - damping) <= 1e-6f * damping)) {
    return TWIP_LOOP_ERROR_MOTOR;
  }
  S->config = *c;
  twip_loop_reset(S);
  return TWIP_CTRL_OK;
}

void twip_loop_reset(twip_loop_t *S)
{
  const twip_loop_config_t *c = &S->config;
  const float *x0 = c->x0;
  twip_ctrl_reset(&S->controller);
  S->theta = x0[6];
  S->tilt[0] = x0[6];
  S->tilt[1] = 0.0f;
  for (int i = 0; i < 3; ++i) {
    S->tilt[2 + i] = c->tilt_p0[i];
  }
  S->ekf[0] = x0[0];
  S->ekf[1] = x0[1];
  S->ekf[2] = wrap_pi(x0[2]);
  S->ekf[3] = x0[5];
  for (int i = 0, n = 4; i < 4; ++i) { /* P, upper triangle row by row: diagonal from ekf_p0 */
    for (int j = i; j < 4; ++j) {
      S->ekf[n++] = i == j ? c->ekf_p0[i] : 0.0f;
    }
  }
  S->fix[0] = S->blended[0] = x0[0];
  S->fix[1] = S->blended[1] = x0[1];
  S->speeds[0] = x0[5];
  S->speeds[1] = x0[3];
  S->origin[0] = S->origin[1] = 0.0f;
  S->origin[2] = x0[6];
  S->origin[3] = x0[4];
  S->origin[4] = x0[2];
  for (int i = 0; i < 2; ++i) {
    S->counts[i] = S->counts_prev[i] = 0;
    S->raw_prev[i] = 0u;
  }
  for (int i = 0; i < 3; ++i) {
    S->gyro[i] = S->gyro_raw[i] = 0.0f;
    S->gyro_same[i] = 0u;
  }
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    S->x_hat[i] = x0[i];
  }
  S->started = 0u;
  S->rejected = 0u;
  S->duty_limited_for = 0u;
}

/* The counter's step since the last read, sign-extended from counter_bits (the timer wraps there). */
static int32_t counter_step(uint32_t now, uint32_t before, uint32_t bits)
{
  const uint32_t shift = 32u - bits;
  const uint32_t step = (now - before) << shift;
  return (int32_t)step / (int32_t)(1u << shift); /* arithmetic shift, defined for any sign */
}

void twip_loop_step(twip_loop_t *S, const twip_loop_frame_t *frame, const twip_ctrl_reference_t *reference,
                    twip_loop_output_t *out)
{
  const twip_loop_config_t *c = &S->config;
  uint32_t faults = 0u;

  /* gyro: a bad axis holds its last good value */
  float gyro_ok[3];
  for (int i = 0; i < 3; ++i) {
    const float g = frame->gyro[i];
    int ok = 1;
    if (!isfinite(g)) {
      faults |= TWIP_LOOP_GYRO_NONFINITE;
      ok = 0;
    } else if (fabsf(g) >= c->gyro_range) {
      faults |= TWIP_LOOP_GYRO_SATURATED;
      ok = 0;
    }
    if (frame->imu_new && S->started) {
      S->gyro_same[i] = (g == S->gyro_raw[i]) ? S->gyro_same[i] + 1u : 0u;
    }
    S->gyro_raw[i] = g;
    if (c->stuck_samples > 0u && S->gyro_same[i] > c->stuck_samples) {
      faults |= TWIP_LOOP_GYRO_STUCK;
      ok = 0;
    }
    if (ok) {
      S->gyro[i] = g;
    }
    gyro_ok[i] = ok ? 1.0f : 0.0f;
  }
  const float *gyro = S->gyro;

  /* accelerometer: a bad sample is skipped (gyro only) */
  float accel[3];
  int accel_ok = frame->imu_new != 0u;
  for (int i = 0; i < 3; ++i) {
    const float a = frame->accel[i];
    const int good = isfinite(a) && fabsf(a) <= c->accel_range;
    if (!good && (i != 1)) {
      accel_ok = 0;
      faults |= TWIP_LOOP_ACCEL_BAD;
    }
    accel[i] = isfinite(a) ? a : 0.0f;
  }
  const float imu[4] = {gyro[1], accel[0], accel[2], accel_ok ? 1.0f : 0.0f};

  float theta, theta_dot;
  if (c->estimators == TWIP_LOOP_KALMAN) {
    float tilt_next[5], rate[1];
    TWIP_LOOP_FN(tilt_kalman)(S->tilt, imu, c->kalman_k, tilt_next, rate);
    for (int i = 0; i < 5; ++i) {
      S->tilt[i] = tilt_next[i];
    }
    theta = S->tilt[0];
    theta_dot = rate[0];
  } else {
    float next[1], angle[1];
    TWIP_LOOP_FN(tilt_complementary)(&S->theta, imu, c->complementary_k, next, angle);
    theta = next[0];
    theta_dot = gyro[1];
  }
  S->theta = theta;

  /* encoders: unwrapped steps; a jump holds the counter */
  int encoder_ok = 1;
  int32_t steps[2];
  for (int i = 0; i < 2; ++i) {
    const int32_t step = S->started ? counter_step(frame->counts[i], S->raw_prev[i], c->counter_bits) : 0;
    S->raw_prev[i] = frame->counts[i];
    steps[i] = step;
    if ((uint32_t)(step < 0 ? -step : step) > c->max_counts_per_period) {
      faults |= TWIP_LOOP_ENCODER_JUMP;
      encoder_ok = 0;
    } else {
      S->counts[i] += step;
    }
  }
  const float counts[4] = {(float)S->counts[0], (float)S->counts[1], (float)S->counts_prev[0],
                           (float)S->counts_prev[1]};
  const float tilt[2] = {theta, theta_dot};
  float odometry[6];
  TWIP_LOOP_FN(encoder_odometry)(counts, S->origin, S->speeds, tilt, c->odometry_k, c->wheels, odometry);
  S->counts_prev[0] = S->counts[0];
  S->counts_prev[1] = S->counts[1];
  const float enc_ok = (S->started && encoder_ok) ? 1.0f : 0.0f;
  if (S->started && encoder_ok) {
    S->speeds[0] = odometry[2];
    S->speeds[1] = odometry[3];
  }
  const float x_v = odometry[0], delta_enc = odometry[1], v_raw = odometry[4], omega_raw = odometry[5];

  /* ranges: a bad one is left out */
  float ranges[4], valid[4];
  int any = 0;
  for (int i = 0; i < 4; ++i) {
    const float d = frame->ranges[i];
    const int good = isfinite(d) && d > 0.0f && d <= c->range_max;
    if (frame->uwb_new && !good) {
      faults |= TWIP_LOOP_RANGE_BAD;
    }
    ranges[i] = good ? d : 0.0f;
    valid[i] = (good && frame->uwb_new) ? 1.0f : 0.0f;
    any |= valid[i] > 0.0f;
  }

  float x_hat[TWIP_CTRL_NX];
  float rejected[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  if (c->estimators == TWIP_LOOP_KALMAN) {
    const float theta_in[1] = {theta};
    const float gyro_in[3] = {gyro[0], gyro[2], gyro_ok[0] < gyro_ok[2] ? gyro_ok[0] : gyro_ok[2]};
    /* the odometry's heading as near the EKF's (wrapped) heading as the turns allow */
    const float encoders[4] = {v_raw, omega_raw, S->ekf[2] + wrap_pi(delta_enc - S->ekf[2]), enc_ok};
    float next[14], omega[1];
    TWIP_LOOP_FN(ekf)(S->ekf, ranges, valid, c->anchors, c->tag, theta_in, gyro_in, encoders, c->ekf_k, next, omega,
                      rejected);
    for (int i = 0; i < 14; ++i) {
      S->ekf[i] = next[i];
    }
    S->ekf[2] = wrap_pi(S->ekf[2]);
    x_hat[0] = S->ekf[0];
    x_hat[1] = S->ekf[1];
    x_hat[2] = S->ekf[2];
    x_hat[5] = S->ekf[3];
    x_hat[3] = omega[0];
  } else {
    if (any) { /* without a valid range both forms hold the last position exactly: skipped */
      const float attitude[2] = {theta, delta_enc};
      float position[2], count[1];
      if (c->estimators == TWIP_LOOP_PAPER) {
        TWIP_LOOP_FN(uwb_closed_form)(ranges, valid, c->anchors, c->tag, attitude, S->fix, position, count);
      } else {
        TWIP_LOOP_FN(uwb_gauss_newton)(ranges, valid, c->anchors, c->tag, attitude, S->fix, c->gate, position, count,
                                       rejected);
      }
      S->fix[0] = position[0];
      S->fix[1] = position[1];
    }
    x_hat[0] = S->fix[0];
    x_hat[1] = S->fix[1];
    if (c->position_blend > 0.0f) { /* dead reckoning on the last estimate's v and delta (32), pulled to the fix */
      const float ds = c->complementary_k[1] * S->x_hat[5];
      const float px = S->blended[0] + ds * cosf(S->x_hat[2]), py = S->blended[1] + ds * sinf(S->x_hat[2]);
      S->blended[0] = px + c->position_blend * (S->fix[0] - px);
      S->blended[1] = py + c->position_blend * (S->fix[1] - py);
      x_hat[0] = S->blended[0];
      x_hat[1] = S->blended[1];
    }
    x_hat[2] = wrap_pi(delta_enc);
    x_hat[5] = S->speeds[0];
    x_hat[3] = S->speeds[1];
  }
  for (int i = 0; i < 4; ++i) {
    if (rejected[i] > 0.5f) {
      faults |= TWIP_LOOP_RANGE_REJECTED;
      S->rejected++;
    }
  }
  x_hat[4] = x_v;
  x_hat[6] = theta;
  x_hat[7] = theta_dot;
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    if (!isfinite(x_hat[i])) { /* cannot happen with finite inputs; never hand the controller a NaN */
      x_hat[i] = S->x_hat[i];
      faults |= TWIP_LOOP_ESTIMATE_NONFINITE;
    }
    S->x_hat[i] = x_hat[i];
  }
  S->started = 1u;

  /* the controller, on the estimate and the wrapped reference */
  twip_ctrl_measurement_t measurement;
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    measurement.x[i] = x_hat[i];
  }
  twip_ctrl_reference_t r = *reference;
  r.r[2] = wrap_pi(r.r[2]);
  twip_ctrl_command_t command;
  twip_ctrl_step(&S->controller, &measurement, &r, &command);
  faults |= command.faults;

  /* torque to duty at the shaft speeds (left, right), within +-1; a fault: 0. A duty at its limit is a
   * torque at the motor's: flagged, and held beyond saturation_periods a fault, as the runtime treats the
   * torque limit. The back-EMF is the shaft's speed relative to the body, which is what the encoders on
   * the shafts count: this period's steps, 2 pi / (cpr dt) each, half a period old. Not the speed
   * rebuilt from the estimate, (v -+ omega D / 2) / r - theta_dot: its v is filtered (tau_v, the EKF),
   * about 10 ms late, and that late back-EMF term tips the circle over (tests/test_loop_fall.py). On
   * the first frame and after a counter jump there are no steps: the estimate's speeds then. */
  const float r_wheel = c->wheels[0], half_track = 0.5f * c->wheels[1];
  const float per_step = 2.0f * LOOP_PI / (c->odometry_k[0] * c->odometry_k[1]);
  float duties[TWIP_CTRL_NU];
  int limited = 0;
  for (int i = 0; i < TWIP_CTRL_NU; ++i) {
    const float wheel = enc_ok > 0.5f ? (float)steps[i] * per_step
                                      : (x_hat[5] + (i == 0 ? -half_track : half_track) * x_hat[3]) / r_wheel -
                                            x_hat[7];
    float duty = command.tau[i] / c->stall_torque + wheel / c->no_load_speed;
    duty = duty > 1.0f ? 1.0f : (duty < -1.0f ? -1.0f : duty);
    if ((command.faults & TWIP_CTRL_FAULTS) || !isfinite(duty)) {
      duty = 0.0f;
    }
    limited |= !(fabsf(duty) < 1.0f);
    duties[i] = duty;
  }
  S->duty_limited_for = limited ? S->duty_limited_for + 1u : 0u;
  faults |= limited ? TWIP_CTRL_SATURATED : 0u;
  const uint32_t held = c->controller.saturation_periods;
  if (held > 0u && S->duty_limited_for > held) {
    faults |= TWIP_CTRL_SATURATION_HELD;
    S->duty_limited_for = 0u;
    for (int i = 0; i < TWIP_CTRL_NC; ++i) { /* the state reset, as twip_ctrl_step resets it */
      S->controller.c[i] = 0.0f;
    }
    duties[0] = duties[1] = 0.0f;
  }
  for (int i = 0; i < TWIP_CTRL_NU; ++i) {
    out->duty[i] = duties[i];
    out->tau[i] = command.tau[i];
  }
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    out->x_hat[i] = x_hat[i];
  }
  out->faults = faults;
}
