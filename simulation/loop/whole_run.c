/* A whole closed-loop run in one call: the generated controller step at each control period, the
 * generated DC-motor model (optional), RK4 substeps of the generated plant, the body-mass step, the
 * failure criteria and logging every few periods into the caller's buffers. The same loop, step by
 * step, as twip.simulation.loop.closed_loop.simulate; twip.simulation.loop.whole_run calls it through ctypes
 * (which releases the GIL for the call).
 *
 * Compiled with -DTWIP_RUN_MODEL=<model>, e.g. derived, and -I generated/<model>: it includes that
 * model's generated double source (plant, motor, double laws) and float32 source (laws an MCU runs). */
#include <math.h>
#include <stddef.h>

#define TWIP_RUN_STR_(a) #a
#define TWIP_RUN_STR(a) TWIP_RUN_STR_(a)
#define TWIP_RUN_CAT_(a, b) a##b
#define TWIP_RUN_CAT(a, b) TWIP_RUN_CAT_(a, b)
#define TWIP_RUN_FILE(suffix) TWIP_RUN_STR(TWIP_RUN_CAT(TWIP_RUN_CAT(twip_, TWIP_RUN_MODEL), suffix))

#include TWIP_RUN_FILE(_param.c)
#include TWIP_RUN_FILE(_param_f32.c)

#define PLANT(name) TWIP_RUN_CAT(TWIP_RUN_CAT(twip_, TWIP_RUN_MODEL), TWIP_RUN_CAT(_param_, name))
#define NX 8
#define NU 2
#define NP 9
#define MAX_SLOTS 64

/* A generated controller step of either precision: (x, r, c, k, p) -> (u, c_next, diag). */
typedef void (*law64_t)(const double *, const double *, const double *, const double *, const double *,
                        double *, double *, double *);
typedef void (*law32_t)(const float *, const float *, const float *, const float *, const float *,
                        float *, float *, float *);

/* Sizes, schedule and limits of one run (see twip.simulation.loop.whole_run for each field). */
typedef struct {
  int n_steps, substeps, log_every, nr, nc, nk, nd;
  double dt, h;
  int mass_index, mass_step_at;          /* p_plant[mass_index] = mass_after from step mass_step_at on (-1: none) */
  double mass_after;
  int theta_index, v_index, saturated_index;
  double fall_angle, speed_limit, saturation_time;
  int use_motor;
  double motor[2];                       /* stall torque [N m], no-load speed [rad/s] */
} twip_run_config_t;

/* Outcome: 0 none, 1 non-finite state, 2 fall, 3 speed runaway, 4 saturation held. */
typedef struct {
  int failure, steps, logged, periods_at_limit, episodes;
  double failed_at, longest;
} twip_run_result_t;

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

static int failure_of(const twip_run_config_t *cfg, const double x[NX], double held)
{
  for (int i = 0; i < NX; ++i) {
    if (!isfinite(x[i])) return 1;
  }
  if (fabs(x[cfg->theta_index]) > cfg->fall_angle) return 2;
  if (fabs(x[cfg->v_index]) > cfg->speed_limit) return 3;
  if (held > cfg->saturation_time) return 4;
  return 0;
}

/* law64 or law32 (the other NULL); r_table: n_steps rows of nr; the log buffers hold
 * ceil(n_steps / log_every) rows: time, x (NX), r (nr), u (NU), diag (nd), c (nc); x_final gets
 * the state at the end (after the last period, or at the failure). */
int twip_whole_run(const twip_run_config_t *cfg, law64_t law64, law32_t law32, const double *x0,
                   const double *r_table, const double *k, const double *p_nominal, const double *p_plant0,
                   double *log_time, double *log_x, double *log_r, double *log_u, double *log_diag,
                   double *log_c, double *x_final, twip_run_result_t *result)
{
  double x[NX], p_plant[NP], u[NU], duty[NU], c[MAX_SLOTS] = {0}, c_next[MAX_SLOTS], diag[MAX_SLOTS];
  float x32[NX], r32[MAX_SLOTS], c32[MAX_SLOTS] = {0}, k32[MAX_SLOTS], p32[NP], u32[NU], c32_next[MAX_SLOTS],
      diag32[MAX_SLOTS];
  double held = 0.0;
  if (cfg->nr > MAX_SLOTS || cfg->nc > MAX_SLOTS || cfg->nk > MAX_SLOTS || cfg->nd > MAX_SLOTS) return -1;
  for (int i = 0; i < NX; ++i) x[i] = x0[i];
  for (int i = 0; i < NP; ++i) {
    p_plant[i] = p_plant0[i];
    p32[i] = (float)p_nominal[i];
  }
  for (int i = 0; i < cfg->nk; ++i) k32[i] = (float)k[i];
  result->failure = 0;
  result->steps = result->logged = result->periods_at_limit = result->episodes = 0;
  result->failed_at = NAN;
  result->longest = 0.0;
  for (int n = 0; n < cfg->n_steps; ++n) {
    const double t = n * cfg->dt;
    const double *r = r_table + (size_t)n * (size_t)cfg->nr;
    result->steps++;
    if (cfg->mass_step_at >= 0 && n >= cfg->mass_step_at) p_plant[cfg->mass_index] = cfg->mass_after;
    if (law64) {
      law64(x, r, c, k, p_nominal, u, c_next, diag);
      for (int i = 0; i < cfg->nc; ++i) c[i] = c_next[i];
    } else {
      for (int i = 0; i < NX; ++i) x32[i] = (float)x[i];
      for (int i = 0; i < cfg->nr; ++i) r32[i] = (float)r[i];
      law32(x32, r32, c32, k32, p32, u32, c32_next, diag32);
      for (int i = 0; i < cfg->nc; ++i) c[i] = c32[i] = c32_next[i];
      for (int i = 0; i < NU; ++i) u[i] = u32[i];
      for (int i = 0; i < cfg->nd; ++i) diag[i] = diag32[i];
    }
    int at_limit = diag[cfg->saturated_index] > 0.5;
    if (cfg->use_motor) {
      double commanded[NU] = {u[0], u[1]};
      PLANT(dc_motor)(x, commanded, cfg->motor, p_plant, u, duty);
      for (int i = 0; i < NU; ++i) at_limit |= fabs(duty[i]) >= 1.0;
    }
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
      for (int i = 0; i < cfg->nr; ++i) log_r[row * (size_t)cfg->nr + (size_t)i] = r[i];
      for (int i = 0; i < NU; ++i) log_u[row * NU + (size_t)i] = u[i];
      for (int i = 0; i < cfg->nd; ++i) log_diag[row * (size_t)cfg->nd + (size_t)i] = diag[i];
      for (int i = 0; i < cfg->nc; ++i) log_c[row * (size_t)cfg->nc + (size_t)i] = c[i];
    }
    for (int s = 0; s < cfg->substeps; ++s) rk4(x, u, p_plant, cfg->h);
    result->failure = failure_of(cfg, x, held);
    if (result->failure) {
      result->failed_at = t + cfg->dt;
      break;
    }
  }
  for (int i = 0; i < NX; ++i) x_final[i] = x[i];
  return 0;
}
