/* MPS2 AN386 (QEMU mps2-an386): 4 MB ZBT SSRAM1 at 0 holds the image, 4 MB SSRAM2/3 at 0x20000000 the data. */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
INCLUDE firmware/boards/sections.ld
