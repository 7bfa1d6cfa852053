# An STM32F405-class board (e.g. STM32F405RG: 1 MB flash at 0x08000000, 128 KB SRAM, 64 KB CCM).
BOARD_LDSCRIPT := firmware/boards/stm32f405/memory.ld
# The reset clock (16 MHz HSI). A port that starts the PLL (168 MHz) overrides twip_port_init and
# sets this to match.
BOARD_CORE_HZ := 16000000
BOARD_IRQS := 82
# No console: the weak defaults (no output, exit = halt) apply; a port adds its UART and motor driver.
BOARD_SOURCES :=
