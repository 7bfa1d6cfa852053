/* The board port on the host, for the host build of the example firmware (same app, same
 * controller code, compiled by gcc): stdout instead of semihosting, no timer. */
#include <stdio.h>
#include <stdlib.h>

#include "twip_port.h"

void twip_port_init(uint32_t rate_hz)
{
  (void)rate_hz;
}

void twip_port_wait_period(void)
{
}

void twip_port_write_command(const twip_ctrl_command_t *command)
{
  (void)command;
}

void twip_port_puts(const char *text)
{
  fputs(text, stdout);
}

void twip_port_exit(int status)
{
  fflush(stdout);
  exit(status);
}
