# The target core: everything that says which CPU the firmware is built for, in one place.
# Another Cortex-M is one edit of this file (or a copy selected with FW_TARGET=<name>), e.g. an M7
# with a double-precision FPU: -mcpu=cortex-m7 -mfpu=fpv5-d16 (then the float64 build runs on the FPU).
TARGET_CROSS := arm-none-eabi-
TARGET_CPU_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
# a * b + c as one VFMA.F32 (one rounding instead of two): about 80 fewer instructions per 2S-B step.
# The target's torques then differ from the host's unfused float32 build by float32 rounding, which
# the processor-in-the-loop tolerance (twice the float32 noise floor) already allows.
TARGET_FP_FLAGS := -ffp-contract=fast
# Register renaming after allocation (GCC's -frename-registers: not on at -O2 for ARM): the second
# scheduling pass then finds fewer false dependencies; measured 2 to 4 instructions and 1 to 3 % of
# the cycles less per law step (L-B: one instruction more, fewer cycles; bench/firmware.py).
TARGET_OPT_FLAGS := -frename-registers



# The core the processor-in-the-loop harness (twip.simulation.mcu.pil) emulates.
TARGET_UNICORN_CPU := CORTEX_M4
