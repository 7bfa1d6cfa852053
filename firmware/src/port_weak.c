/* Weak defaults of the board port (twip_port.h) for any Cortex-M: SysTick period, no I/O. */
#include "twip_port.h"

#include <math.h>

#ifndef TWIP_BOARD_CORE_HZ
#error "TWIP_BOARD_CORE_HZ (the SysTick clock) comes from the board file"
#endif

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

/* Periods elapsed; written by SysTick_Handler (startup.c). */
extern volatile uint32_t twip_port_ticks;

__attribute__((weak)) void twip_port_init(uint32_t rate_hz)
{
  SYST_RVR = (uint32_t)TWIP_BOARD_CORE_HZ / rate_hz - 1u;
  SYST_CVR = 0u;
  SYST_CSR = 0x7u; /* processor clock, interrupt, enable */
}

__attribute__((weak)) void twip_port_wait_period(void)
{
  uint32_t start = twip_port_ticks;
  while (twip_port_ticks == start) {
    __asm volatile("wfi");
  }
}

__attribute__((weak)) void twip_port_read_measurement(twip_ctrl_measurement_t *measurement)
{
  for (int i = 0; i < TWIP_CTRL_NX; ++i) {
    measurement->x[i] = NAN;
  }
}

__attribute__((weak)) void twip_port_read_reference(twip_ctrl_reference_t *reference)
{
  for (int i = 0; i < TWIP_CTRL_NR; ++i) {
    reference->r[i] = 0.0f;
  }
}

__attribute__((weak)) void twip_port_write_command(const twip_ctrl_command_t *command)
{
  (void)command;
}

__attribute__((weak)) void twip_port_puts(const char *text)
{
  (void)text;
}

__attribute__((weak)) void twip_port_exit(int status)
{
  (void)status;
  for (;;) {
    __asm volatile("wfi");
  }
}
