/* Example firmware: a fixed-rate control loop. Each period: wait for the timer, read the
 * measurement and the reference, step the controller, write the torques and print them as the
 * bits of the floats (exact: what the tests compare), then in decimal with the fault flags by name
 * (for a reader; no printf: printing a float would promote it to double). The
 * measurements, references, gains and limits are in the generated twip_app_data.c
 * (firmware/app_data.py); the example overrides the port's sensor hooks with them. */
#include <math.h>
#include <stdint.h>

#include "twip_ctrl.h"
#include "twip_port.h"

#ifndef TWIP_APP_LAW
#error "TWIP_APP_LAW (a generated control law, twip_<model>_fw_control_<name>_law) comes from firmware.mk"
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

/* value in decimal with 6 digits after the point, e.g. "-0.012345" (|value| < 2147: torques [N m]). */
static char *put_decimal(char *out, float value)
{
  if (!(value == value)) {
    *out++ = 'n', *out++ = 'a', *out++ = 'n';
    return out;
  }
  *out++ = value < 0.0f ? '-' : '+';
  float magnitude = fabsf(value) < 2147.0f ? fabsf(value) : 2147.0f;
  uint32_t micro = (uint32_t)(magnitude * 1e6f + 0.5f);
  char digits[10];
  int n = 0;
  for (uint32_t whole = micro / 1000000u; n == 0 || whole > 0u; whole /= 10u) {
    digits[n++] = (char)('0' + whole % 10u);
  }
  while (n > 0) {
    *out++ = digits[--n];
  }
  *out++ = '.';
  for (uint32_t scale = 100000u, fraction = micro % 1000000u; scale > 0u; scale /= 10u) {
    *out++ = (char)('0' + (fraction / scale) % 10u);
  }
  return out;
}

/* The names of the flags set in faults, joined by '|', or "none". */
static char *put_faults(char *out, uint32_t faults)
{
  static const struct {
    uint32_t flag;
    const char *name;
  } names[] = {{TWIP_CTRL_MEASUREMENT_NONFINITE, "measurement-nonfinite"},
               {TWIP_CTRL_MEASUREMENT_RANGE, "measurement-range"},
               {TWIP_CTRL_REFERENCE_NONFINITE, "reference-nonfinite"},
               {TWIP_CTRL_OUTPUT_NONFINITE, "output-nonfinite"},
               {TWIP_CTRL_SATURATED, "saturated"},
               {TWIP_CTRL_SATURATION_HELD, "saturation-held"},
               {TWIP_CTRL_STATE_AT_BOUND, "state-at-bound"}};
  int first = 1;
  for (unsigned i = 0; i < sizeof names / sizeof names[0]; ++i) {
    if (faults & names[i].flag) {
      if (!first) {
        *out++ = '|';
      }
      for (const char *c = names[i].name; *c; ++c) {
        *out++ = *c;
      }
      first = 0;
    }
  }
  if (first) {
    *out++ = 'n', *out++ = 'o', *out++ = 'n', *out++ = 'e';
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
  twip_ctrl_config_t config = {&TWIP_APP_LAW, twip_app_gains, twip_app_torque_limit, {0.0f},
                               (uint32_t)twip_app_rate_hz}; /* a second at the limit: the study's failure */
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    config.measurement_limit[i] = twip_app_measurement_limit[i];
  }
  const twip_ctrl_status_t status = twip_ctrl_init(&controller, &config);
  if (status != TWIP_CTRL_OK) {
    char line[] = "twip: invalid controller settings (status -0)\n";
    line[sizeof line - 4] = (char)('0' - (int)status);
    twip_port_puts(line);
    twip_port_exit(1);
  }
  twip_port_init((uint32_t)twip_app_rate_hz);
  twip_port_puts("twip: period tau_l tau_r faults (hex: period, float bits, flags)  tau_l tau_r [N m] faults\n");
  for (period = 0u; period < twip_app_periods; ++period) {
    twip_ctrl_measurement_t measurement;
    twip_ctrl_reference_t reference;
    twip_ctrl_command_t command;
    twip_port_wait_period();
    twip_port_read_measurement(&measurement);
    twip_port_read_reference(&reference);
    twip_ctrl_step(&controller, &measurement, &reference, &command);
    twip_port_write_command(&command);

    char line[4 * 9 + 2 + 2 * 13 + 160];
    char *end = put_hex(line, period);
    for (int i = 0; i < TWIP_CTRL_NU; ++i) {
      *end++ = ' ';
      end = put_hex(end, float_bits(command.tau[i]));
    }
    *end++ = ' ';
    end = put_hex(end, command.faults);
    *end++ = ' ';
    for (int i = 0; i < TWIP_CTRL_NU; ++i) {
      *end++ = ' ';
      end = put_decimal(end, command.tau[i]);
    }
    *end++ = ' ';
    end = put_faults(end, command.faults);
    *end++ = '\n';
    *end = '\0';
    twip_port_puts(line);
  }
  twip_port_puts("twip: done\n");
  twip_port_exit(0);
  return 0;
}
