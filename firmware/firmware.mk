# The firmware (included by the top-level Makefile; run from the checkout's root).
#
#   make firmware   $(FW_BUILD)/: libtwip_<model>_fw.a (runtime + the generated firmware laws and
#                   estimators of generated/<model>/firmware/, one object each), per board
#                   <board>/twip-example.elf (startup, vector table, fixed-rate loop), twip-pil.elf (every
#                   firmware law, for the processor-in-the-loop harness) and twip-pil-f64.elf (the host's
#                   double laws in software double, for a double build on this core), the host build
#                   of the example (host/twip-example) and of the fuzzers (host/twip-fuzz of the
#                   controller, host/twip-fuzz-loop of twip_loop_step, both ASan+UBSan);
#                   prints flash/RAM (size) and the worst stack depth of each step (report.txt)
#   make firmware-qemu   boots the example on QEMU's mps2-an386 and prints its torques
#   make firmware-flags  the compiler, flags and libraries, for scripts that build on top (bench/)
#
# make firmware prints the short table of report.txt (elfcheck summary), not the compiler's command
# lines; V=1 prints those too.
#
# FW_TARGET names the core's settings file (firmware/targets/), FW_BOARDS the board files
# (firmware/boards/<board>/board.mk). FW_GENERATED is the folder of generated code: the default is
# generated/ and its rules in the Makefile; the tests pass an absolute path, which make does not
# try to regenerate.

FW_TARGET ?= cortex-m4f
FW_BOARDS ?= mps2-an386 stm32f405
FW_MODEL ?= derived
FW_CONTROLLER ?= control_2s_b
FW_PERIODS ?= 60
FW_BUILD ?= build/firmware
FW_GENERATED ?= generated
FW_CONTROLLERS := $(CONTROLLERS)
FW_ESTIMATORS := $(ESTIMATORS)
FW_QEMU ?= qemu-system-arm
Q := $(if $(filter 1,$(V)),,@)

include firmware/targets/$(FW_TARGET).mk

FW_CC := $(TARGET_CROSS)gcc
FW_AR := $(TARGET_CROSS)ar
FW_SIZE := $(TARGET_CROSS)size
FW_HOST_CC ?= gcc
FW_MODEL_MACRO := TWIP_$(shell echo '$(FW_MODEL)' | tr a-z A-Z)
FW_FW := $(FW_GENERATED)/$(FW_MODEL)/firmware/twip_$(FW_MODEL)_fw
FW_LAW_SOURCES := $(foreach c,$(FW_CONTROLLERS) $(FW_ESTIMATORS),$(FW_FW)_$(c).c)
FW_LAW_OBJECTS := $(foreach c,$(FW_CONTROLLERS) $(FW_ESTIMATORS),$(FW_BUILD)/obj/laws/$(c).o)
FW_F64 := $(FW_GENERATED)/$(FW_MODEL)/twip_$(FW_MODEL)
# No errno from libm (sqrtf is one instruction); FMA contraction on the target only (TARGET_FP_FLAGS).
FW_WARNINGS := -Wall -Wextra -Werror -Wdouble-promotion -Wconversion
FW_COMMON := -std=c99 -O2 -g $(FW_WARNINGS) -fno-math-errno -Ifirmware/include -I$(FW_GENERATED)/$(FW_MODEL)/firmware \
	-DTWIP_CTRL_MODEL_HEADER='"twip_$(FW_MODEL)_fw.h"' -DTWIP_CTRL_MODEL_MACRO=$(FW_MODEL_MACRO)_FW
FW_CFLAGS := $(TARGET_CPU_FLAGS) $(TARGET_FP_FLAGS) $(TARGET_OPT_FLAGS) $(FW_COMMON) -ffunction-sections -fdata-sections -fstack-usage
FW_LDFLAGS := $(TARGET_CPU_FLAGS) -nostartfiles --specs=nano.specs -Wl,--gc-sections
FW_LDLIBS := -lm -lc -lgcc
FW_PIL_UNDEFINED := $(foreach c,$(FW_CONTROLLERS) $(FW_ESTIMATORS),-Wl,--undefined=twip_$(FW_MODEL)_fw_$(c)) \
	$(foreach c,$(FW_CONTROLLERS),-Wl,--undefined=twip_$(FW_MODEL)_fw_$(c)_law) \
	-Wl,--undefined=twip_ctrl_step -Wl,--undefined=twip_ctrl_init -Wl,--undefined=twip_loop_step \
	-Wl,--undefined=twip_loop_init_flat
FW_PIL64_UNDEFINED := $(foreach c,$(FW_CONTROLLERS),-Wl,--undefined=twip_$(FW_MODEL)_$(c))
FW_SAN := -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer

define fw_board_vars
include firmware/boards/$(1)/board.mk
FW_LDSCRIPT_$(1) := $$(BOARD_LDSCRIPT)
FW_DEFS_$(1) := -DTWIP_BOARD_CORE_HZ=$$(BOARD_CORE_HZ)u -DTWIP_BOARD_IRQS=$$(BOARD_IRQS)
FW_SOURCES_$(1) := firmware/src/startup.c firmware/src/port_weak.c $$(BOARD_SOURCES)
endef
$(foreach board,$(FW_BOARDS),$(eval $(call fw_board_vars,$(board))))

FW_LIB := $(FW_BUILD)/libtwip_$(FW_MODEL)_fw.a
FW_PIL := $(FW_BUILD)/twip-pil.elf
FW_PIL64 := $(FW_BUILD)/twip-pil-f64.elf
FW_APP_DATA := $(FW_BUILD)/twip_app_data.c
FW_EXAMPLES := $(foreach board,$(FW_BOARDS),$(FW_BUILD)/$(board)/twip-example.elf)
FW_HOST_EXAMPLE := $(FW_BUILD)/host/twip-example
FW_HOST_FUZZ := $(FW_BUILD)/host/twip-fuzz
FW_HOST_FUZZ_LOOP := $(FW_BUILD)/host/twip-fuzz-loop
# Every object depends on the files that set its flags too: an edit of the target's flags (say
# -O2 -> -Os, or TARGET_OPT_FLAGS) rebuilds it, where before the old objects stayed.
FW_FLAG_FILES := firmware/firmware.mk firmware/targets/$(FW_TARGET).mk
FW_HEADERS := $(wildcard firmware/include/*.h) $(FW_FW).h $(FW_FLAG_FILES)
# the loop's fuzz (ASan and UBSan): bench/firmware.py runs its 10^6 frames, the tests fewer
# the loop the fuzz runs: a test passes a mutated copy (and its own FW_BUILD) to see the fuzz fail
FW_FUZZ_LOOP_SOURCE ?= firmware/src/twip_loop.c
FW_PIL_BOARD := mps2-an386

.PHONY: firmware firmware-qemu firmware-flags

firmware: $(FW_LIB) $(FW_EXAMPLES) $(FW_PIL) $(FW_PIL64) $(FW_HOST_EXAMPLE) $(FW_HOST_FUZZ) $(FW_HOST_FUZZ_LOOP) \
		$(FW_BUILD)/report.txt
	@$(PYTHON) -m twip.simulation.mcu.elfcheck summary $(FW_BUILD)/report.txt
	@echo "(the whole report: $(FW_BUILD)/report.txt)"

# Objects of the target, one folder per board for the board-specific ones.
$(FW_BUILD)/obj/twip_ctrl.o: firmware/src/twip_ctrl.c $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -c $< -o $@
$(FW_BUILD)/obj/twip_loop.o: firmware/src/twip_loop.c $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -c $< -o $@
$(FW_BUILD)/obj/twip_loop_flat.o: firmware/src/twip_loop_flat.c $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -c $< -o $@
$(FW_BUILD)/obj/laws/%.o: $(FW_FW)_%.c $(FW_FW).h $(FW_FLAG_FILES)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -c $< -o $@
$(FW_BUILD)/obj/twip_$(FW_MODEL).o: $(FW_F64).c $(FW_F64).h $(FW_FLAG_FILES)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -I$(FW_GENERATED)/$(FW_MODEL) -c $< -o $@
$(FW_BUILD)/obj/pil.o: firmware/src/pil.c $(FW_FW).h $(FW_FLAG_FILES)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -DTWIP_PIL_HEADER='"twip_$(FW_MODEL)_fw.h"' -DTWIP_PIL_MACRO=$(FW_MODEL_MACRO)_FW -DTWIP_PIL_NO_DIAG -DTWIP_PIL_RUNTIME -c $< -o $@
$(FW_BUILD)/obj/pil-f64.o: firmware/src/pil.c $(FW_F64).h $(FW_FLAG_FILES)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -I$(FW_GENERATED)/$(FW_MODEL) -DTWIP_PIL_HEADER='"twip_$(FW_MODEL).h"' -DTWIP_PIL_MACRO=$(FW_MODEL_MACRO) -DTWIP_PIL_REAL=double -c $< -o $@
$(FW_BUILD)/obj/main.o: firmware/app/main.c $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -DTWIP_APP_LAW=twip_$(FW_MODEL)_fw_$(FW_CONTROLLER)_law -c $< -o $@
$(FW_BUILD)/obj/twip_app_data.o: $(FW_APP_DATA) $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) -c $< -o $@

# The example's canned measurements: the first periods of a closed loop of the study.
$(FW_APP_DATA): simulation/mcu/app_data.py params/control.toml params/scenarios.toml params/twip.toml \
		$(FW_GENERATED)/$(FW_MODEL)/baked.py $(FW_GENERATED)/$(FW_MODEL)/param.py | $(VENV)
	$(Q)$(PYTHON) -m twip.simulation.mcu.app_data --model $(FW_MODEL) --controller $(FW_CONTROLLER) --periods $(FW_PERIODS) --out $@

$(FW_LIB): $(FW_BUILD)/obj/twip_ctrl.o $(FW_BUILD)/obj/twip_loop.o $(FW_BUILD)/obj/twip_loop_flat.o $(FW_LAW_OBJECTS)
	@rm -f $@
	$(Q)$(FW_AR) rcs $@ $^

define fw_board_object
$(FW_BUILD)/$(1)/obj/$(basename $(notdir $(2))).o: $(2) $(FW_HEADERS) firmware/boards/$(1)/board.mk
	@mkdir -p $$(@D)
	$(Q)$(FW_CC) $(FW_CFLAGS) $(FW_DEFS_$(1)) -c $$< -o $$@
endef
$(foreach board,$(FW_BOARDS),$(foreach s,$(FW_SOURCES_$(board)),$(eval $(call fw_board_object,$(board),$(s)))))

define fw_board_rules
$(FW_BUILD)/$(1)/twip-example.elf: $(foreach s,$(FW_SOURCES_$(1)),$(FW_BUILD)/$(1)/obj/$(basename $(notdir $(s))).o) \
		$(FW_BUILD)/obj/main.o $(FW_BUILD)/obj/twip_app_data.o $(FW_LIB) $(FW_LDSCRIPT_$(1)) firmware/boards/sections.ld
	$(Q)$(FW_CC) $(FW_LDFLAGS) -T $(FW_LDSCRIPT_$(1)) -Wl,-Map,$$(@:.elf=.map) -o $$@ $$(filter %.o %.a,$$^) $(FW_LDLIBS)
endef
$(foreach board,$(FW_BOARDS),$(eval $(call fw_board_rules,$(board))))

# Every law (kept by --undefined) and the runtime, for the harness; float64: soft double on this core.
$(FW_PIL): $(FW_BUILD)/$(FW_PIL_BOARD)/obj/startup.o $(FW_BUILD)/obj/pil.o $(FW_LIB)
	$(Q)$(FW_CC) $(FW_LDFLAGS) -T $(FW_LDSCRIPT_$(FW_PIL_BOARD)) $(FW_PIL_UNDEFINED) -Wl,-Map,$(@:.elf=.map) -o $@ $^ $(FW_LDLIBS)
$(FW_PIL64): $(FW_BUILD)/$(FW_PIL_BOARD)/obj/startup.o $(FW_BUILD)/obj/pil-f64.o $(FW_BUILD)/obj/twip_$(FW_MODEL).o
	$(Q)$(FW_CC) $(FW_LDFLAGS) -T $(FW_LDSCRIPT_$(FW_PIL_BOARD)) $(FW_PIL64_UNDEFINED) -o $@ $^ $(FW_LDLIBS)

# The same example and controller code on the host (gcc), and the fuzzer under ASan and UBSan.
$(FW_HOST_EXAMPLE): firmware/app/main.c firmware/host/port_host.c firmware/src/twip_ctrl.c $(FW_FW)_$(FW_CONTROLLER).c $(FW_APP_DATA) $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_COMMON) -DTWIP_APP_LAW=twip_$(FW_MODEL)_fw_$(FW_CONTROLLER)_law -o $@ $(filter %.c,$^) -lm
# The sanitized objects are compiled once for both fuzzers (a law's ASan build is the slow part), and
# a mutated loop (FW_FUZZ_LOOP_SOURCE, the fuzz's own tests) recompiles only itself.
FW_SAN_OBJ := $(FW_BUILD)/host/obj-san
FW_SAN_OBJECTS := $(FW_SAN_OBJ)/twip_ctrl.o $(foreach c,$(FW_CONTROLLERS) $(FW_ESTIMATORS),$(FW_SAN_OBJ)/laws/$(c).o)
$(FW_SAN_OBJ)/laws/%.o: $(FW_FW)_%.c $(FW_FW).h $(FW_FLAG_FILES)
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_COMMON) -O1 $(FW_SAN) -c $< -o $@
$(FW_SAN_OBJ)/twip_ctrl.o: firmware/src/twip_ctrl.c $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_COMMON) -O1 $(FW_SAN) -c $< -o $@
$(FW_HOST_FUZZ_LOOP): firmware/host/fuzz_loop.c $(FW_FUZZ_LOOP_SOURCE) $(FW_SAN_OBJECTS) $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_COMMON) -O1 $(FW_SAN) -o $@ $(filter %.c %.o,$^) -lm
$(FW_HOST_FUZZ): firmware/host/fuzz.c $(FW_SAN_OBJECTS) $(FW_HEADERS)
	@mkdir -p $(@D)
	$(Q)$(FW_HOST_CC) $(FW_COMMON) -O1 $(FW_SAN) -DTWIP_FUZZ_PREFIX=twip_$(FW_MODEL)_fw_ -o $@ $(filter %.c %.o,$^) -lm

$(FW_BUILD)/report.txt: $(FW_EXAMPLES) $(FW_PIL) simulation/mcu/elfcheck.py | $(VENV)
	$(Q)$(PYTHON) -m twip.simulation.mcu.elfcheck report --size $(FW_SIZE) --su-dir $(FW_BUILD) --out $@ \
		--steps 'twip_$(FW_MODEL)_fw_.*' --steps 'twip_loop_(step|init)$$' --indirect 'twip_ctrl_step=twip_$(FW_MODEL)_fw_control_.*_step' \
		--indirect 'twip_ctrl_init=twip_$(FW_MODEL)_fw_control_.*_gains' \
		$(FW_EXAMPLES) $(FW_PIL)

firmware-qemu: $(FW_BUILD)/$(FW_PIL_BOARD)/twip-example.elf
	$(FW_QEMU) -M mps2-an386 -nographic -semihosting -monitor none -serial none -kernel $<

firmware-flags:
	@echo 'CC=$(FW_CC)'
	@echo 'CFLAGS=$(FW_CFLAGS)'
	@echo 'LDFLAGS=$(FW_LDFLAGS) -T $(FW_LDSCRIPT_$(FW_PIL_BOARD))'
	@echo 'LDLIBS=$(FW_LDLIBS)'
	@echo 'STARTUP=$(FW_BUILD)/$(FW_PIL_BOARD)/obj/startup.o'
	@echo 'PIL_SOURCE=firmware/src/pil.c'
	@echo 'UNICORN_CPU=$(TARGET_UNICORN_CPU)'
