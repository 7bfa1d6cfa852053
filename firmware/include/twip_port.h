/**
 * @file twip_port.h
 * @brief What a board port provides to the control loop. Every hook has a weak default
 *        (src/port_weak.c); a board overrides the ones it has hardware for.
 */
#ifndef TWIP_PORT_H
#define TWIP_PORT_H

#include <stdint.h>

#include "twip_ctrl.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * @brief Start the clocks and the period timer. Default: SysTick at rate_hz from TWIP_BOARD_CORE_HZ.
 * @param[in] rate_hz control rate [Hz]
 */
void twip_port_init(uint32_t rate_hz);

/** @brief Block until the next control period starts. Default: sleep (WFI) until the next SysTick. */
void twip_port_wait_period(void);

/**
 * @brief Read the state estimate of this period. Default: NaN (no sensor), so the controller
 *        reports TWIP_CTRL_MEASUREMENT_NONFINITE and commands zero torque.
 * @param[out] measurement state
 */
void twip_port_read_measurement(twip_ctrl_measurement_t *measurement);

/**
 * @brief The reference of this period. Default: standing still at the origin.
 * @param[out] reference x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot
 */
void twip_port_read_reference(twip_ctrl_reference_t *reference);

/**
 * @brief Apply the torques to the motors. Default: nothing (no motor driver).
 * @param[in] command torques and flags
 */
void twip_port_write_command(const twip_ctrl_command_t *command);

/**
 * @brief Write a NUL-terminated line to the console. Default: nothing.
 * @param[in] text
 */
void twip_port_puts(const char *text);

/**
 * @brief Stop (end of the example's periods). Default: halt in a WFI loop.
 * @param[in] status 0 for success
 */
void twip_port_exit(int status);

#ifdef __cplusplus
}
#endif

#endif /* TWIP_PORT_H */
