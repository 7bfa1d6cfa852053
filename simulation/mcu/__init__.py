"""The MCU side in Python: processor in the loop on an emulated Cortex-M4F, its cycle estimate,
the firmware ELF's checks and the example firmware's data."""
