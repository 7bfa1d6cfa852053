/* The loop of firmware/src/twip_loop.c on the host: its firmware C (runtime, loop, the generated float32
 * laws and estimators) compiled with the model's double plant, for two callers (twip.simulation.loop.loop_run):
 *
 * - twip_loop_host_*: set up a loop from flat arrays and step it with one frame, for the per-step path
 *   (sensors and plant stepped from Python);
 * - twip_loop_whole_run: a whole run in one call, the sensors' models (their noise drawn beforehand by
 *   the Python models' own generators, in their order), the loop, the motors and RK4 substeps of the
 *   plant, as the per-step path does them, operation for operation.
 *
 * Compiled with -DTWIP_RUN_MODEL=<model> and -I generated/<model> -I generated/<model>/firmware
 * -I firmware/include -I firmware/src. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define TWIP_RUN_STR_(a) #a
#define TWIP_RUN_STR(a) TWIP_RUN_STR_(a)
#define TWIP_RUN_CAT_(a, b) a##b
#define TWIP_RUN_CAT(a, b) TWIP_RUN_CAT_(a, b)
#define TWIP_RUN_FILE(suffix) TWIP_RUN_STR(TWIP_RUN_CAT(TWIP_RUN_CAT(twip_, TWIP_RUN_MODEL), suffix))

#include TWIP_RUN_FILE(_param.c)
#include TWIP_RUN_FILE(_fw_control_p_d.c)
#include TWIP_RUN_FILE(_fw_control_p_b.c)
#include TWIP_RUN_FILE(_fw_control_s_d.c)
#include TWIP_RUN_FILE(_fw_control_s_b.c)
#include TWIP_RUN_FILE(_fw_control_2s_d.c)
#include TWIP_RUN_FILE(_fw_control_2s_b.c)
#include TWIP_RUN_FILE(_fw_control_stw_direct.c)
#include TWIP_RUN_FILE(_fw_control_rasmc_direct.c)
#include TWIP_RUN_FILE(_fw_control_l_d.c)
#include TWIP_RUN_FILE(_fw_control_l_b.c)
#include TWIP_RUN_FILE(_fw_control_lqr_direct.c)
#include TWIP_RUN_FILE(_fw_tilt_complementary.c)
#include TWIP_RUN_FILE(_fw_tilt_kalman.c)
#include TWIP_RUN_FILE(_fw_encoder_odometry.c)
#include TWIP_RUN_FILE(_fw_uwb_closed_form.c)
#include TWIP_RUN_FILE(_fw_uwb_gauss_newton.c)
#include TWIP_RUN_FILE(_fw_ekf.c)
#include "twip_ctrl.c"
#include "twip_loop.c"
#include "twip_loop_flat.c"

#define PLANT(name) TWIP_RUN_CAT(TWIP_RUN_CAT(twip_, TWIP_RUN_MODEL), TWIP_RUN_CAT(_param_, name))
#define FW(name) TWIP_RUN_CAT(TWIP_RUN_CAT(twip_, TWIP_RUN_MODEL), TWIP_RUN_CAT(_fw_, name))
#define NX 8
#define NU 2
#define NP 9

/* The laws by index, in the order of twip.params.names.COMBINATIONS. */
static const twip_ctrl_law_t *const laws[] = {
  &FW(control_p_d_law), &FW(control_p_b_law), &FW(control_s_d_law), &FW(control_s_b_law), &FW(control_2s_d_law),
  &FW(control_2s_b_law), &FW(control_stw_direct_law), &FW(control_rasmc_direct_law), &FW(control_l_d_law),
  &FW(control_l_b_law), &FW(control_lqr_direct_law),
};
#define N_LAWS ((int)(sizeof laws / sizeof laws[0]))

/* Bytes of a twip_loop_t, for the caller to allocate. */
int twip_loop_host_size(void)
{
  return (int)sizeof(twip_loop_t);
}

/* twip_loop_init_flat (firmware/src/twip_loop_flat.c) with the law of index integers[0]; -18 for an index
 * out of range. */
int twip_loop_host_init(twip_loop_t *S, const float *reals, const int32_t *integers)
{
  if (integers[0] < 0 || integers[0] >= N_LAWS) return -18;
  return (int)twip_loop_init_flat(S, laws[integers[0]], reals, integers);
}

/* Ranges the gate left out since the reset. */
uint32_t twip_loop_host_rejected(const twip_loop_t *S)
{
  return S->rejected;
}

/* One step from the frame's fields; out = duty (2), tau (2), x_hat (NX); c = the controller state. */
void twip_loop_host_step(twip_loop_t *S, const float *ranges, uint32_t uwb_new, const float *gyro, const float *accel,
                         uint32_t imu_new, const uint32_t *counts, const float *reference, float *out, float *c,
                         uint32_t *faults)
{
  twip_loop_frame_t frame;
  twip_ctrl_reference_t r;
  twip_loop_output_t o;
  for (int i = 0; i < 4; ++i) frame.ranges[i] = ranges[i];
  for (int i = 0; i < 3; ++i) {
    frame.gyro[i] = gyro[i];
    frame.accel[i] = accel[i];
  }
  frame.uwb_new = uwb_new;
  frame.imu_new = imu_new;
  frame.counts[0] = counts[0];
  frame.counts[1] = counts[1];
  for (int i = 0; i < TWIP_CTRL_NR; ++i) r.r[i] = reference[i];
  twip_loop_step(S, &frame, &r, &o);
  for (int i = 0; i < NU; ++i) {
    out[i] = o.duty[i];
    out[NU + i] = o.tau[i];
  }
  for (int i = 0; i < NX; ++i) out[2 * NU + i] = o.x_hat[i];
  for (int i = 0; i < TWIP_CTRL_NC; ++i) c[i] = S->controller.c[i];
  *faults = o.faults;
}

/* ---- the whole run ---------------------------------------------------------------------------- */

/* Sizes, schedule, sensors and limits of one run (twip.simulation.loop.loop_run._RunConfig). */
typedef struct {
  int n_steps, substeps, log_every, n_uwb, n_imu;
  double dt, h;
  double motor[2];                        /* stall torque [N m], no-load speed [rad/s] */
  double fall_angle, speed_limit, saturation_time;
  double anchors[12];                     /* A0..A3 */
  double tag_height, imu_height, r, D, g; /* the sensors' geometry and gravity */
  double uwb_period, imu_period, slack;   /* update periods [s], the sample-time slack */
  double range_noise, outlier_probability, dropout_probability;
  double gyro_std, accel_std, walk;       /* per-sample std devs, bias walk per sample */
  double counts_per_revolution;
} twip_loop_run_config_t;

typedef struct {
  int failure, steps, logged, periods_at_limit, episodes, uwb_logged;
  double failed_at, longest;
} twip_loop_run_result_t;

static void rk4(double x[NX], const double u[NU], const double p[NP], double h)
{
  double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
  PLANT(xdot)(x, u, p, k1);
  for (int i = 0; i < NX; ++i) y[i] = x[i] + (0.5 * h) * k1[i];
  PLANT(xdot)(y, u, p, k2);
  for (int i = 0; i < NX; ++i) y[i] = x[i] + (0.5 * h) * k2[i];
  PLANT(xdot)(y, u, p, k3);
  for (int i = 0; i < NX; ++i) y[i] = x[i] + h * k3[i];
  PLANT(xdot)(y, u, p, k4);
  for (int i = 0; i < NX; ++i) x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* sensor_models._Rate.due: once per period at the first time at or after each sample time. */
static int due(double t, double *next, double period, double slack)
{
  if (t < *next - slack) return 0;
  *next = (floor((t + slack) / period) + 1.0) * period;
  return 1;
}

/* The motors' torques for the duties at the plant's true shaft speeds (twip.derivation.dc_motor). */
void twip_loop_motor_torques(const double *cfg_motor, const double x[NX], const double p[NP], const double duty[NU],
                             double u[NU])
{
  const double r = p[3], D = p[8];
  const double w[NU] = {(x[5] - x[3] * D / 2.0) / r - x[7], (x[5] + x[3] * D / 2.0) / r - x[7]};
  for (int i = 0; i < NU; ++i) u[i] = cfg_motor[0] * (duty[i] - w[i] / cfg_motor[1]);
}

/* The whole run: S set up by twip_loop_host_init; r_table n_steps rows of TWIP_CTRL_NR; uwb_noise n_uwb
 * rows of 16 (normal 4, uniform 4, exponential 4 (scaled), uniform 4), imu_noise 6 + 9 n_imu normals
 * (gyro and accel bias, then per sample gyro 3, accel 3, walk 3); logs of ceil(n_steps / log_every)
 * rows: time, x (NX), r (NR), u (NU, the motors' torques), duty (NU), x_hat (NX), c (NC), faults; log_uwb
 * n_uwb rows of 7, one per range update: t, the four ranges as the loop got them, and the tilt and heading
 * it estimated in that period (what the vehicle records: experiment.metrics.recorded_fixes). */
int twip_loop_whole_run(const twip_loop_run_config_t *cfg, twip_loop_t *S, const double *x0, const double *r_table,
                        const double *p_plant, const double *uwb_noise, const double *imu_noise, double *log_time,
                        double *log_x, double *log_r, double *log_u, double *log_duty, double *log_x_hat,
                        double *log_c, uint32_t *log_faults, double *log_uwb, double *x_final,
                        twip_loop_run_result_t *result)
{
  double x[NX], applied[NU] = {0.0, 0.0}, xdot[NX];
  double uwb_next = 0.0, imu_next = 0.0, held = 0.0;
  double gyro_bias[3], accel_bias[3], gyro_held[3] = {0.0, 0.0, 0.0}, accel_held[3] = {0.0, 0.0, cfg->g};
  float ranges[4], gyro[3], accel[3];
  int uwb_i = 0, imu_i = 0;
  for (int i = 0; i < NX; ++i) x[i] = x0[i];
  for (int i = 0; i < 3; ++i) {
    gyro_bias[i] = imu_noise[i];
    accel_bias[i] = imu_noise[3 + i];
  }
  result->failure = result->steps = result->logged = result->periods_at_limit = result->episodes = 0;
  result->uwb_logged = 0;
  result->failed_at = NAN;
  result->longest = 0.0;
  twip_loop_reset(S);
  for (int n = 0; n < cfg->n_steps; ++n) {
    const double t = n * cfg->dt;
    const double *r = r_table + (size_t)n * TWIP_CTRL_NR;
    result->steps++;
    PLANT(xdot)(x, applied, p_plant, xdot);
    /* UWB (UwbRanging.measure) */
    int uwb_new = 0;
    if (due(t, &uwb_next, cfg->uwb_period, cfg->slack)) {
      if (uwb_i >= cfg->n_uwb) return -2;
      const double *z = uwb_noise + (size_t)uwb_i++ * 16u;
      const double s = sin(x[6]), c = cos(x[6]);
      const double tag[3] = {x[0] + cfg->tag_height * s * cos(x[2]), x[1] + cfg->tag_height * s * sin(x[2]),
                             cfg->r + cfg->tag_height * c};
      for (int i = 0; i < 4; ++i) {
        const double dx = cfg->anchors[3 * i] - tag[0], dy = cfg->anchors[3 * i + 1] - tag[1],
                     dz = cfg->anchors[3 * i + 2] - tag[2];
        double d = sqrt(dx * dx + dy * dy + dz * dz) + cfg->range_noise * z[i];
        d = d + (double)(z[4 + i] < cfg->outlier_probability) * z[8 + i];
        if (z[12 + i] < cfg->dropout_probability) d = NAN;
        ranges[i] = (float)d;
      }
      uwb_new = 1;
    } else {
      for (int i = 0; i < 4; ++i) ranges[i] = NAN;
    }
    /* IMU (Imu.measure): held between samples */
    int imu_new = 0;
    if (due(t, &imu_next, cfg->imu_period, cfg->slack)) {
      if (imu_i >= cfg->n_imu) return -3;
      const double *z = imu_noise + 6u + (size_t)imu_i++ * 9u;
      const double s = sin(x[6]), c = cos(x[6]), h = cfg->imu_height;
      const double omega = x[3], v = x[5], theta_dot = x[7];
      const double v_dot = xdot[5], omega_dot = xdot[3], theta_ddot = xdot[7];
      const double rates[3] = {-x[3] * sin(x[6]), x[7], x[3] * cos(x[6])};
      const double a1 = v_dot + h * (theta_ddot * c - (theta_dot * theta_dot) * s) - h * (omega * omega) * s;
      const double a2 = v * omega + 2.0 * h * theta_dot * omega * c + h * omega_dot * s;
      const double a3 = -h * (theta_ddot * s + (theta_dot * theta_dot) * c) + cfg->g;
      const double force[3] = {c * a1 - s * a3, a2, s * a1 + c * a3};
      for (int i = 0; i < 3; ++i) {
        gyro_held[i] = rates[i] + gyro_bias[i] + cfg->gyro_std * z[i];
        accel_held[i] = force[i] + accel_bias[i] + cfg->accel_std * z[3 + i];
      }
      for (int i = 0; i < 3; ++i) gyro_bias[i] = gyro_bias[i] + cfg->walk * z[6 + i];
      imu_new = 1;
    }
    for (int i = 0; i < 3; ++i) {
      gyro[i] = (float)gyro_held[i];
      accel[i] = (float)accel_held[i];
    }
    /* encoders: floor(phi cpr / (2 pi)) of the wheels' angles relative to the body, as the timer holds them */
    uint32_t counts[2];
    const double phi[2] = {(x[4] - x[2] * cfg->D / 2.0) / cfg->r - x[6], (x[4] + x[2] * cfg->D / 2.0) / cfg->r - x[6]};
    for (int i = 0; i < 2; ++i) {
      const double whole = floor(phi[i] * cfg->counts_per_revolution / (2.0 * 3.141592653589793));
      counts[i] = (uint32_t)(int64_t)whole;
    }
    /* the loop */
    float reference[TWIP_CTRL_NR], out[2 * NU + NX], c32[TWIP_CTRL_NC];
    uint32_t faults;
    for (int i = 0; i < TWIP_CTRL_NR; ++i) reference[i] = (float)r[i];
    twip_loop_host_step(S, ranges, (uint32_t)uwb_new, gyro, accel, (uint32_t)imu_new, counts, reference, out, c32,
                        &faults);
    if (uwb_new) {
      double *row = log_uwb + (size_t)result->uwb_logged++ * 7u;
      row[0] = t;
      for (int i = 0; i < 4; ++i) row[1 + i] = ranges[i];
      row[5] = out[2 * NU + 6];
      row[6] = out[2 * NU + 2];
    }
    double duty[NU], u[NU];
    for (int i = 0; i < NU; ++i) duty[i] = out[i];
    twip_loop_motor_torques(cfg->motor, x, p_plant, duty, u);
    const int at_limit = fabs(duty[0]) >= 1.0 || fabs(duty[1]) >= 1.0 || (faults & TWIP_CTRL_SATURATED) != 0u;
    if (at_limit) {
      result->episodes += held == 0.0;
      held += cfg->dt;
      result->periods_at_limit++;
      if (held > result->longest) result->longest = held;
    } else {
      held = 0.0;
    }
    if (n % cfg->log_every == 0) {
      const size_t row = (size_t)result->logged++;
      log_time[row] = t;
      for (int i = 0; i < NX; ++i) log_x[row * NX + (size_t)i] = x[i];
      for (int i = 0; i < TWIP_CTRL_NR; ++i) log_r[row * TWIP_CTRL_NR + (size_t)i] = r[i];
      for (int i = 0; i < NU; ++i) {
        log_u[row * NU + (size_t)i] = u[i];
        log_duty[row * NU + (size_t)i] = duty[i];
      }
      for (int i = 0; i < NX; ++i) log_x_hat[row * NX + (size_t)i] = out[2 * NU + i];
      for (int i = 0; i < TWIP_CTRL_NC; ++i) log_c[row * TWIP_CTRL_NC + (size_t)i] = c32[i];
      log_faults[row] = faults;
    }
    for (int i = 0; i < NU; ++i) applied[i] = u[i];
    for (int s = 0; s < cfg->substeps; ++s) rk4(x, u, p_plant, cfg->h);
    int failure = 0;
    for (int i = 0; i < NX; ++i) {
      if (!isfinite(x[i])) failure = 1;
    }
    if (!failure && fabs(x[6]) > cfg->fall_angle) failure = 2;
    if (!failure && fabs(x[5]) > cfg->speed_limit) failure = 3;
    if (!failure && held > cfg->saturation_time) failure = 4;
    if (failure) {
      result->failure = failure;
      result->failed_at = t + cfg->dt;
      break;
    }
  }
  for (int i = 0; i < NX; ++i) x_final[i] = x[i];
  return 0;
}
