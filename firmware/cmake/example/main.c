/* The installed library (TWIP_MODEL=derived) from a user's build: set up 2S-B with unit gains at the
 * forms the laws fix, step it upright at rest and with a NaN tilt, and print the torques' finiteness
 * and the fault flags of each step. */
#include <math.h>
#include <stdio.h>

#include "twip_ctrl.h"

int main(void)
{
  float gains[TWIP_CTRL_NK];
  for (int i = 0; i < TWIP_CTRL_NK; ++i) {
    gains[i] = 1.0f;
  }
  gains[0] = 0.001f; /* dt */
  static const int form_slots[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_SLOTS;
  static const float form_values[TWIP_CTRL_NFORMS] = TWIP_CTRL_FORM_VALUES;
  for (int i = 0; i < TWIP_CTRL_NFORMS; ++i) {
    gains[form_slots[i]] = form_values[i];
  }
  twip_ctrl_config_t config = {&twip_derived_fw_control_2s_b_law, gains, 1.0f, {0.0f}, 0u};
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    config.measurement_limit[i] = i == TWIP_CTRL_X_THETA ? 1.5707964f : 1e4f;
  }
  static twip_ctrl_t controller;
  const twip_ctrl_status_t status = twip_ctrl_init(&controller, &config);
  if (status != TWIP_CTRL_OK) {
    printf("init refused: status %d\n", (int)status);
    return 1;
  }
  twip_ctrl_reference_t reference = {{1.0f, 0.0f, 1.5707964f, 0.5f, 0.5f, 0.0f, 0.0f}};
  twip_ctrl_measurement_t measurement = {{1.0f, 0.0f, 1.5707964f, 0.0f, 0.0f, 0.0f, 0.05f, 0.0f}};
  twip_ctrl_command_t command;
  for (int step = 0; step < 2; ++step) {
    if (step == 1) {
      measurement.x[TWIP_CTRL_X_THETA] = NAN;
    }
    twip_ctrl_step(&controller, &measurement, &reference, &command);
    printf("step %d: finite %d faults %u\n", step, isfinite(command.tau[0]) && isfinite(command.tau[1]),
           (unsigned)command.faults);
  }
  return 0;
}
