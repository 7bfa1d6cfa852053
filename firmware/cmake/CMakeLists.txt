# The firmware library as a CMake package, for users who build with CMake (make firmware is the
# project's own build). It compiles the controller runtime (firmware/src/twip_ctrl.c), the loop
# (firmware/src/twip_loop.c) and every generated firmware law and estimator of
# generated/<model>/firmware/, and installs the library, its headers and a package file:
#
#   cmake -S firmware/cmake -B build/cmake [-DTWIP_MODEL=paper] \
#         [-DCMAKE_TOOLCHAIN_FILE=firmware/cmake/cortex-m4f.cmake]
#   cmake --build build/cmake && cmake --install build/cmake --prefix <dir>
#
# and in a user's project: find_package(twip REQUIRED) ... target_link_libraries(app PRIVATE twip::fw).
cmake_minimum_required(VERSION 3.16)
project(twip_firmware LANGUAGES C)

get_filename_component(TWIP_ROOT "${CMAKE_CURRENT_LIST_DIR}/../.." ABSOLUTE)
set(TWIP_MODEL "derived" CACHE STRING "model of the generated laws: derived or paper")
set(TWIP_GENERATED "${TWIP_ROOT}/generated" CACHE PATH "folder of the generated code")
string(TOUPPER "${TWIP_MODEL}" TWIP_MODEL_UPPER)
set(TWIP_FIRMWARE_DIR "${TWIP_GENERATED}/${TWIP_MODEL}/firmware")
file(GLOB TWIP_LAWS CONFIGURE_DEPENDS "${TWIP_FIRMWARE_DIR}/twip_${TWIP_MODEL}_fw_*.c")
if(NOT TWIP_LAWS)
  message(FATAL_ERROR "no generated firmware code in ${TWIP_FIRMWARE_DIR}: run `twip generate`")
endif()

# The controller runtime and the loop from a sensor frame to motor duties (twip_loop_step, with its
# flat-array configuration for PIL and ctypes), as make firmware builds them.
add_library(twip_fw STATIC "${TWIP_ROOT}/firmware/src/twip_ctrl.c" "${TWIP_ROOT}/firmware/src/twip_loop.c"
            "${TWIP_ROOT}/firmware/src/twip_loop_flat.c" ${TWIP_LAWS})
add_library(twip::fw ALIAS twip_fw)
set_target_properties(twip_fw PROPERTIES OUTPUT_NAME "twip_${TWIP_MODEL}_fw" C_STANDARD 99 C_STANDARD_REQUIRED ON
                      C_EXTENSIONS OFF EXPORT_NAME fw)
target_include_directories(twip_fw PUBLIC
  "$<BUILD_INTERFACE:${TWIP_ROOT}/firmware/include;${TWIP_FIRMWARE_DIR}>" "$<INSTALL_INTERFACE:include/twip>")
target_compile_definitions(twip_fw PUBLIC "TWIP_CTRL_MODEL_HEADER=\"twip_${TWIP_MODEL}_fw.h\""
                           "TWIP_CTRL_MODEL_MACRO=TWIP_${TWIP_MODEL_UPPER}_FW")
# The flags of firmware/firmware.mk: no errno from libm; the warnings the generated code is held to.
target_compile_options(twip_fw PRIVATE -O2 -Wall -Wextra -Werror -Wdouble-promotion -Wconversion -fno-math-errno
                       -ffunction-sections -fdata-sections)
target_link_libraries(twip_fw PUBLIC m)

install(TARGETS twip_fw EXPORT twipTargets ARCHIVE DESTINATION lib)
install(FILES "${TWIP_ROOT}/firmware/include/twip_ctrl.h" "${TWIP_ROOT}/firmware/include/twip_loop.h"
              "${TWIP_ROOT}/firmware/include/twip_port.h"
              "${TWIP_FIRMWARE_DIR}/twip_${TWIP_MODEL}_fw.h" DESTINATION include/twip)
install(EXPORT twipTargets NAMESPACE twip:: FILE twipConfig.cmake DESTINATION lib/cmake/twip)
