# Arm MPS2 with the AN386 image (Cortex-M4F), as QEMU emulates it: qemu-system-arm -M mps2-an386.
BOARD_LDSCRIPT := firmware/boards/mps2-an386/memory.ld
# SysTick runs on the processor clock; QEMU models the AN386's 25 MHz.
BOARD_CORE_HZ := 25000000
# External interrupts in the vector table (AN386: 32 lines used by the FPGA peripherals).
BOARD_IRQS := 32
# Semihosting console and exit (QEMU -semihosting; on a board, a debugger must be attached).
BOARD_SOURCES := firmware/boards/mps2-an386/port.c
