/* MPS2 AN386 under QEMU: console and exit through Arm semihosting (qemu-system-arm -semihosting). */
#include "twip_port.h"

static void semihost(uint32_t operation, const void *argument)
{
  register uint32_t r0 __asm("r0") = operation;
  register const void *r1 __asm("r1") = argument;
  __asm volatile("bkpt #0xAB" : "+r"(r0) : "r"(r1) : "memory");
}

void twip_port_puts(const char *text)
{
  semihost(0x04u, text); /* SYS_WRITE0 */
}

void twip_port_exit(int status)
{
  /* SYS_EXIT with ADP_Stopped_ApplicationExit (QEMU exits 0) or ADP_Stopped_RunTimeError (1). */
  semihost(0x18u, (const void *)(uintptr_t)(status == 0 ? 0x20026u : 0x20023u));
  for (;;) {
  }
}
