/* Cortex-M startup: vector table, reset (FPU on, .data copied, .bss zeroed, main), SysTick. */
#include <stdint.h>

#ifndef TWIP_BOARD_IRQS
#error "TWIP_BOARD_IRQS (external interrupts of the vector table) comes from the board file"
#endif

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);

volatile uint32_t twip_port_ticks;

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void);

void Reset_Handler(void)
{
  /* CP10 and CP11 full access before any floating-point instruction. */
  SCB_CPACR |= 0xFu << 20;
  __asm volatile("dsb\n\tisb" ::: "memory");
  /* volatile: keeps GCC from turning the loops into memcpy/memset calls before .data exists. */
  volatile uint32_t *src = &_sidata;
  for (volatile uint32_t *dst = &_sdata; dst < &_edata;) {
    *dst++ = *src++;
  }
  for (volatile uint32_t *dst = &_sbss; dst < &_ebss;) {
    *dst++ = 0u;
  }
  (void)main();
  for (;;) {
    __asm volatile("wfi");
  }
}

void Default_Handler(void)
{
  for (;;) {
    __asm volatile("bkpt #0");
  }
}

void SysTick_Handler(void)
{
  twip_port_ticks++;
}

void NMI_Handler(void) __attribute__((weak, alias("Default_Handler")));
void HardFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void MemManage_Handler(void) __attribute__((weak, alias("Default_Handler")));
void BusFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void UsageFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void SVC_Handler(void) __attribute__((weak, alias("Default_Handler")));
void DebugMon_Handler(void) __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler(void) __attribute__((weak, alias("Default_Handler")));

typedef void (*vector_t)(void);

__attribute__((section(".vectors"), used)) static const vector_t vectors[16 + TWIP_BOARD_IRQS] = {
  [0] = (vector_t)(uintptr_t)&_estack,
  [1] = Reset_Handler,
  [2] = NMI_Handler,
  [3] = HardFault_Handler,
  [4] = MemManage_Handler,
  [5] = BusFault_Handler,
  [6] = UsageFault_Handler,
  [11] = SVC_Handler,
  [12] = DebugMon_Handler,
  [14] = PendSV_Handler,
  [15] = SysTick_Handler,
  [16 ... 16 + TWIP_BOARD_IRQS - 1] = Default_Handler,
};
