/* Controller runtime: see twip_ctrl.h. */
#include "twip_ctrl.h"

#include <math.h>

static int all_finite(const float *v, int n)
{
  int ok = 1;
  for (int i = 0; i < n; ++i) {
    ok &= isfinite(v[i]) ? 1 : 0;
  }
  return ok;
}

twip_ctrl_status_t twip_ctrl_init(twip_ctrl_t *S, const twip_ctrl_config_t *config)
{
  if (S == 0 || config == 0 || config->law == 0 || config->gains == 0 || config->law->gains == 0 ||
      config->law->step == 0) {
    return TWIP_CTRL_ERROR_NULL;
  }
  if (!all_finite(config->gains, TWIP_CTRL_NK)) {
    return TWIP_CTRL_ERROR_GAIN_NONFINITE;
  }
  static const int form_slots[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_SLOTS;
  static const float form_values[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_VALUES;
  for (int i = 0; i < TWIP_CTRL_NFORMS; ++i) {
    if (config->gains[form_slots[i]] != form_values[i]) {
      return TWIP_CTRL_ERROR_FORM;
    }
  }
  if (!(config->torque_limit > 0.0f) || !isfinite(config->torque_limit)) {
    return TWIP_CTRL_ERROR_TORQUE_LIMIT;
  }
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    if (!(config->measurement_limit[i] > 0.0f)) { /* also rejects NaN */
      return TWIP_CTRL_ERROR_MEASUREMENT_LIMIT;
    }
  }
  if (config->law->n_g < 1 || config->law->n_g > TWIP_CTRL_NG) {
    return TWIP_CTRL_ERROR_LAW;
  }
  config->law->gains(config->gains, S->g);
  if (!all_finite(S->g, (int)config->law->n_g)) {
    return TWIP_CTRL_ERROR_LAW;
  }
  S->law = config->law;
  for (int i = 0; i < TWIP_CTRL_NK; ++i) {
    S->k[i] = config->gains[i];
  }
  S->torque_limit = config->torque_limit;
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    S->measurement_limit[i] = config->measurement_limit[i];
  }
  S->saturation_periods = config->saturation_periods;
  twip_ctrl_reset(S);
  return TWIP_CTRL_OK;
}

void twip_ctrl_reset(twip_ctrl_t *S)
{
  for (int i = 0; i < TWIP_CTRL_NC; ++i) {
    S->c[i] = 0.0f;
  }
  S->saturated_for = 0u;
  S->faults = 0u;
  S->fault_count = 0u;
}

void twip_ctrl_step(twip_ctrl_t *S, const twip_ctrl_measurement_t *measurement,
                    const twip_ctrl_reference_t *reference, twip_ctrl_command_t *command)
{
  static const float c_limits[TWIP_CTRL_NC] = TWIP_CTRL_C_LIMITS;
  uint32_t faults = 0u;
  float u[TWIP_CTRL_NU] = {0.0f};

  if (!all_finite(measurement->x, TWIP_CTRL_NX)) {
    faults |= TWIP_CTRL_MEASUREMENT_NONFINITE;
  } else {
    for (int i = 0; i < TWIP_CTRL_NX; ++i) {
      if (fabsf(measurement->x[i]) > S->measurement_limit[i]) {
        faults |= TWIP_CTRL_MEASUREMENT_RANGE;
      }
    }
  }
  if (!all_finite(reference->r, TWIP_CTRL_NR)) {
    faults |= TWIP_CTRL_REFERENCE_NONFINITE;
  }
  if (faults == 0u) {
    /* in place: the step reads each slot before it writes it and leaves other laws' slots alone */
    S->law->step(measurement->x, reference->r, S->c, S->g, u, S->c);
    if (all_finite(u, TWIP_CTRL_NU) && all_finite(S->c, TWIP_CTRL_NC)) {
      for (int i = 0; i < TWIP_CTRL_NC; ++i) {
        if (fabsf(S->c[i]) >= c_limits[i]) {
          faults |= TWIP_CTRL_STATE_AT_BOUND;
        }
      }
    } else {
      faults |= TWIP_CTRL_OUTPUT_NONFINITE;
      for (int i = 0; i < TWIP_CTRL_NC; ++i) {
        S->c[i] = 0.0f;
      }
    }
  }
  int at_limit = 0;
  for (int i = 0; i < TWIP_CTRL_NU; ++i) {
    at_limit |= (faults & TWIP_CTRL_FAULTS) == 0u && !(fabsf(u[i]) < S->torque_limit);
  }
  S->saturated_for = at_limit ? S->saturated_for + 1u : 0u;
  if (S->saturation_periods > 0u && S->saturated_for > S->saturation_periods) {
    faults |= TWIP_CTRL_SATURATION_HELD;
    S->saturated_for = 0u;
    for (int i = 0; i < TWIP_CTRL_NC; ++i) {
      S->c[i] = 0.0f;
    }
  }
  for (int i = 0; i < TWIP_CTRL_NU; ++i) {
    float tau = (faults & TWIP_CTRL_FAULTS) ? 0.0f : u[i];
    if (tau >= S->torque_limit) {
      tau = S->torque_limit;
      faults |= TWIP_CTRL_SATURATED;
    } else if (tau <= -S->torque_limit) {
      tau = -S->torque_limit;
      faults |= TWIP_CTRL_SATURATED;
    }
    command->tau[i] = tau;
  }
  if (faults & TWIP_CTRL_FAULTS) {
    S->fault_count++;
  }
  S->faults = faults;
  command->faults = faults;
}
