/* STM32F405xG: 1 MB flash at 0x08000000 (aliased at 0 on boot), SRAM1+SRAM2 128 KB at 0x20000000.
   The 64 KB CCM at 0x10000000 is not used (no DMA there; the stack could go there). */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}
INCLUDE firmware/boards/sections.ld
