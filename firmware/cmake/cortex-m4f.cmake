# CMake toolchain file for the Cortex-M4F: the compiler and core flags come from
# firmware/targets/cortex-m4f.mk (TARGET_CROSS, TARGET_CPU_FLAGS, TARGET_FP_FLAGS, TARGET_OPT_FLAGS), the target's
# one settings file, so make and CMake build for the same core.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

file(STRINGS "${CMAKE_CURRENT_LIST_DIR}/../targets/cortex-m4f.mk" _twip_target REGEX "^TARGET_[A-Z_]+ :=")
foreach(_line IN LISTS _twip_target)
  string(REGEX MATCH "^(TARGET_[A-Z_]+) := (.*)$" _ "${_line}")
  set(${CMAKE_MATCH_1} "${CMAKE_MATCH_2}")
endforeach()
if(NOT TARGET_CROSS OR NOT TARGET_CPU_FLAGS)
  message(FATAL_ERROR "firmware/targets/cortex-m4f.mk: no TARGET_CROSS or TARGET_CPU_FLAGS")
endif()
set(CMAKE_C_COMPILER "${TARGET_CROSS}gcc")
set(CMAKE_AR "${TARGET_CROSS}ar")
set(CMAKE_C_FLAGS_INIT "${TARGET_CPU_FLAGS} ${TARGET_FP_FLAGS} ${TARGET_OPT_FLAGS}")
# An executable (a user's project, firmware/cmake/example/) links newlib's stubs of the system calls
# (_sbrk, _write, _kill, ...: nosys.specs) and newlib-nano; a board with its own syscalls (a UART for
# _write) links those instead, ahead of these.
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nano.specs --specs=nosys.specs")
