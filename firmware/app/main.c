/* Example firmware: a fixed-rate control loop. Each period: wait for the timer, read the
 * measurement and the reference, step the controller, write the torques and print them as the
 * bits of the floats (exact, and no printf: printing a float would promote it to double). The
 * measurements, references, gains and limits are in the generated twip_app_data.c
 * (firmware/app_data.py); the example overrides the port's sensor hooks with them. */
#include <stdint.h>

#include "twip_ctrl.h"
#include "twip_port.h"

#ifndef TWIP_APP_LAW
#error "TWIP_APP_LAW (a generated control step) comes from firmware.mk"
#endif

extern const uint32_t twip_app_periods;
extern const float twip_app_rate_hz;
extern const float twip_app_gains[TWIP_CTRL_NK];
extern const float twip_app_torque_limit;
extern const float twip_app_measurement_limit[TWIP_CTRL_NX];
extern const float twip_app_measurements[][TWIP_CTRL_NX];
extern const float twip_app_references[][TWIP_CTRL_NR];

static uint32_t period;

void twip_port_read_measurement(twip_ctrl_measurement_t *measurement)
{
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    measurement->x[i] = twip_app_measurements[period][i];
  }
}

void twip_port_read_reference(twip_ctrl_reference_t *reference)
{
  for (int i = 0; i < TWIP_CTRL_NR; ++i) {
    reference->r[i] = twip_app_references[period][i];
  }
}

static char *put_hex(char *out, uint32_t value)
{
  for (int shift = 28; shift >= 0; shift -= 4) {
    *out++ = "0123456789abcdef"[(value >> shift) & 0xFu];
  }
  return out;
}

static uint32_t float_bits(float value)
{
  union {
    float f;
    uint32_t u;
  } bits = {value};
  return bits.u;
}

int main(void)
{
  static twip_ctrl_t controller;
  twip_ctrl_config_t config = {TWIP_APP_LAW, twip_app_gains, twip_app_torque_limit, {0.0f}};
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    config.measurement_limit[i] = twip_app_measurement_limit[i];
  }
  if (twip_ctrl_init(&controller, &config) != 0) {
    twip_port_puts("twip: invalid controller settings\n");
    twip_port_exit(1);
  }
  twip_port_init((uint32_t)twip_app_rate_hz);
  twip_port_puts("twip: period tau_l tau_r faults\n");
  for (period = 0u; period < twip_app_periods; ++period) {
    twip_ctrl_measurement_t measurement;
    twip_ctrl_reference_t reference;
    twip_ctrl_command_t command;
    twip_port_wait_period();
    twip_port_read_measurement(&measurement);
    twip_port_read_reference(&reference);
    twip_ctrl_step(&controller, &measurement, &reference, &command);
    twip_port_write_command(&command);

    char line[4 * 9 + 1];
    char *end = put_hex(line, period);
    for (int i = 0; i < TWIP_CTRL_NU; ++i) {
      *end++ = ' ';
      end = put_hex(end, float_bits(command.tau[i]));
    }
    *end++ = ' ';
    end = put_hex(end, command.faults);
    *end++ = '\n';
    *end = '\0';
    twip_port_puts(line);
  }
  twip_port_puts("twip: done\n");
  twip_port_exit(0);
  return 0;
}
