/* A whole closed-loop run in C: the generated controller step at each control period, the generated
 * DC-motor model (optional), RK4 substeps of the generated plant, the body-mass step, the failure
 * criteria and logging every few periods into the caller's buffers. The same loop, step by step, as
 * twip.simulation.loop.closed_loop.simulate; twip.simulation.loop.whole_run calls it through ctypes
 * (which releases the GIL for each call), a chunk of periods per call (twip_run_begin, then
 * twip_run_chunk with that chunk's reference rows), so that only the log grows with the run.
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
#define MAX_DELAY 16 /* control periods of computation delay */

/* A generated controller step of either precision: (x, r, c, k, p) -> (u, c_next, diag). */
typedef void (*law64_t)(const double *, const double *, const double *, const double *, const double *,
                        double *, double *, double *);
typedef void (*law32_t)(const float *, const float *, const float *, const float *, const float *,
                        float *, float *, float *);

/* Sizes, schedule and limits of one run (see twip.simulation.loop.whole_run for each field). */
typedef struct {
  long long n_steps, log_every;
  int substeps, nr, nc, nk, nd;
  double dt, h;
  int mass_index;
  long long mass_step_at;                /* p_plant[mass_index] = mass_after from step mass_step_at on (-1: none) */
  double mass_after;
  int theta_index, v_index, saturated_index;
  double fall_angle, speed_limit, saturation_time;
  int use_motor;
  double motor[2];                       /* stall torque [N m], no-load speed [rad/s] */
  int delay;                             /* the law sees the state of this many periods ago (x0 before), 0..MAX_DELAY */
} twip_run_config_t;

/* Outcome: 0 none, 1 non-finite state, 2 fall, 3 speed runaway, 4 saturation held. */
typedef struct {
  int failure;
  long long steps, logged, periods_at_limit, episodes;
  double failed_at, longest;
} twip_run_result_t;

/* The loop between two calls of twip_run_chunk: a run is run in chunks of periods, each call given
 * the reference rows of its own periods only, so the caller's memory is one chunk of the reference
 * and the log, whatever the run's length. The caller holds it as twip_run_state_size() bytes. */
typedef struct {
  double x[NX], p_plant[NP], c[MAX_SLOTS], held;
  double x0[NX], past[MAX_DELAY + 1][NX]; /* the states of the last delay + 1 periods, by period modulo */
  float c32[MAX_SLOTS];
  long long next;                        /* the next period to run */
} twip_run_state_t;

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

/* The bytes of a twip_run_state_t, for the caller to hold. */
size_t twip_run_state_size(void) { return sizeof(twip_run_state_t); }

/* Start a run: the state at x0, the plant's parameters p_plant0, no controller state, no result yet.
 * Returns -1 when a slot count exceeds MAX_SLOTS or a size is not positive, else 0. */
int twip_run_begin(const twip_run_config_t *cfg, const double *x0, const double *p_plant0, twip_run_state_t *state,
                   twip_run_result_t *result)
{
  if (cfg->nr > MAX_SLOTS || cfg->nc > MAX_SLOTS || cfg->nk > MAX_SLOTS || cfg->nd > MAX_SLOTS) return -1;
  if (cfg->n_steps < 0 || cfg->log_every < 1 || cfg->substeps < 1 || cfg->delay < 0 || cfg->delay > MAX_DELAY) {
    return -1;
  }
  for (int i = 0; i < NX; ++i) state->x[i] = state->x0[i] = x0[i];
  for (int i = 0; i < NP; ++i) state->p_plant[i] = p_plant0[i];
  for (int i = 0; i < MAX_SLOTS; ++i) {
    state->c[i] = 0.0;
    state->c32[i] = 0.0f;
  }
  state->held = 0.0;
  state->next = 0;
  result->failure = 0;
  result->steps = result->logged = result->periods_at_limit = result->episodes = 0;
  result->failed_at = NAN;
  result->longest = 0.0;
  return 0;
}

/* Run periods state->next .. n_end - 1 (fewer when the run fails), law64 or law32 (the other NULL).
 * r_chunk: the reference at those periods, one row of nr each (row 0 is period state->next); the log
 * buffers hold every logged row of the whole run (ceil(n_steps / log_every)): time, x (NX), r (nr),
 * u (NU), diag (nd), c (nc), filled from row result->logged on. Returns -1 for n_end outside
 * [state->next, n_steps], else 0. */
int twip_run_chunk(const twip_run_config_t *cfg, twip_run_state_t *state, long long n_end, law64_t law64,
                   law32_t law32, const double *r_chunk, const double *k, const double *p_nominal,
                   double *log_time, double *log_x, double *log_r, double *log_u, double *log_diag, double *log_c,
                   twip_run_result_t *result)
{
  double u[NU], duty[NU], c_next[MAX_SLOTS], diag[MAX_SLOTS];
  float x32[NX], r32[MAX_SLOTS], k32[MAX_SLOTS], p32[NP], u32[NU], c32_next[MAX_SLOTS], diag32[MAX_SLOTS];
  double *x = state->x, *p_plant = state->p_plant, *c = state->c;
  float *c32 = state->c32;
  const long long first = state->next;
  if (n_end < first || n_end > cfg->n_steps) return -1;
  for (int i = 0; i < NP; ++i) p32[i] = (float)p_nominal[i];
  for (int i = 0; i < cfg->nk; ++i) k32[i] = (float)k[i];
  for (long long n = first; n < n_end && !result->failure; ++n) {
    const double t = (double)n * cfg->dt;
    const double *r = r_chunk + (size_t)(n - first) * (size_t)cfg->nr;
    result->steps++;
    state->next = n + 1;
    if (cfg->mass_step_at >= 0 && n >= cfg->mass_step_at) p_plant[cfg->mass_index] = cfg->mass_after;
    /* the state the law sees: this period's, or with a computation delay that of delay periods ago */
    const double *seen = x;
    if (cfg->delay > 0) {
      for (int i = 0; i < NX; ++i) state->past[n % (MAX_DELAY + 1)][i] = x[i];
      seen = n < cfg->delay ? state->x0 : state->past[(n - cfg->delay) % (MAX_DELAY + 1)];
    }
    if (law64) {
      law64(seen, r, c, k, p_nominal, u, c_next, diag);
      for (int i = 0; i < cfg->nc; ++i) c[i] = c_next[i];
    } else {
      for (int i = 0; i < NX; ++i) x32[i] = (float)seen[i];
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
      result->episodes += state->held == 0.0;
      state->held += cfg->dt;
      result->periods_at_limit++;
      if (state->held > result->longest) result->longest = state->held;
    } else {
      state->held = 0.0;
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
    result->failure = failure_of(cfg, x, state->held);
    if (result->failure) result->failed_at = t + cfg->dt;
  }
  return 0;
}

/* The state now: after the last period run, or at the failure. */
void twip_run_state_x(const twip_run_state_t *state, double *x_final)
{
  for (int i = 0; i < NX; ++i) x_final[i] = state->x[i];
}
