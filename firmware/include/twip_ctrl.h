/**
 * @file twip_ctrl.h
 * @brief Controller runtime around the generated float32 control laws, shaped like CMSIS-DSP's
 *        controller functions (arm_pid_init_f32 / arm_pid_f32): the caller owns the state, no heap,
 *        no hidden globals.
 *
 * The arithmetic is a generated firmware law `twip_<model>_fw_control_<name>_law` (generated/<model>/
 * firmware/: one file per law, the forms a vehicle runs, no diagnostics) in two parts: `gains`, every
 * value of the gains alone, which init evaluates once into S->g; and `step`, the rest, every period.
 * This wrapper guards its inputs, saturates its torques and says why with fault flags:
 * - a non-finite or out-of-range measurement, or a non-finite reference, gives zero torque (motors
 *   off) and leaves the controller state as it was;
 * - a non-finite torque or controller state out of the law (never seen; a last line of defence) gives
 *   zero torque and resets the controller state;
 * - a torque held at its limit for more than saturation_periods periods in a row (the law's state
 *   wound up, or the vehicle lost): zero torque for that period and the controller state reset;
 * - otherwise each torque is clamped to +-torque_limit (flag TWIP_CTRL_SATURATED, also set when the
 *   law's own limit, gain torque_limit, held the torque); TWIP_CTRL_STATE_AT_BOUND says that an
 *   integrator of the law is at its stated bound (TWIP_CTRL_C_LIMITS).
 *
 * The model is chosen at compile time: TWIP_CTRL_MODEL_HEADER names the generated header
 * ("twip_derived_fw.h") and TWIP_CTRL_MODEL_MACRO its macro prefix (TWIP_DERIVED_FW).
 */
#ifndef TWIP_CTRL_H
#define TWIP_CTRL_H

#include <stdint.h>

#ifndef TWIP_CTRL_MODEL_HEADER
#define TWIP_CTRL_MODEL_HEADER "twip_derived_fw.h"
#define TWIP_CTRL_MODEL_MACRO TWIP_DERIVED_FW
#endif
#include TWIP_CTRL_MODEL_HEADER

#ifdef __cplusplus
extern "C" {
#endif

#define TWIP_CTRL_PASTE_(a, b) a##b
#define TWIP_CTRL_PASTE(a, b) TWIP_CTRL_PASTE_(a, b)
#define TWIP_CTRL_NX TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _NX)         /**< state (measurement) length */
#define TWIP_CTRL_NU TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _NU)         /**< torques: tau_l, tau_r */
#define TWIP_CTRL_NR TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _R_LEN)      /**< reference length */
#define TWIP_CTRL_NC TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _C_LEN)      /**< controller state length */
#define TWIP_CTRL_NK TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _K_LEN)      /**< gain vector length */
#define TWIP_CTRL_NFORMS TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FORMS_LEN)  /**< gain slots the laws fix */
#define TWIP_CTRL_FORM_SLOTS TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FORM_SLOTS)   /**< their indices in k */
#define TWIP_CTRL_FORM_VALUES TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FORM_VALUES) /**< the values they need */
#define TWIP_CTRL_X_THETA TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _X_THETA) /**< tilt slot of x */
#define TWIP_CTRL_NG TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _G_MAX)       /**< longest g of the laws */
#define TWIP_CTRL_C_LIMITS TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _C_LIMITS) /**< |c_i| bound of the laws */

/** Fault and status flags of a step (twip_ctrl_command_t::faults, twip_ctrl_t::faults). */
#define TWIP_CTRL_MEASUREMENT_NONFINITE 0x01u /**< a measurement is NaN or Inf: zero torque */
#define TWIP_CTRL_MEASUREMENT_RANGE     0x02u /**< |x_i| > measurement_limit[i] (e.g. fallen): zero torque */
#define TWIP_CTRL_REFERENCE_NONFINITE   0x04u /**< a reference is NaN or Inf: zero torque */
#define TWIP_CTRL_OUTPUT_NONFINITE      0x08u /**< the law gave a non-finite value: zero torque, state reset */
#define TWIP_CTRL_SATURATION_HELD       0x20u /**< a torque at its limit beyond saturation_periods: zero
                                                   torque, state reset */
#define TWIP_CTRL_FAULTS 0x2Fu                /**< the flags that turn the motors off */
#define TWIP_CTRL_SATURATED             0x10u /**< a torque is at the limit (status, not a fault) */
#define TWIP_CTRL_STATE_AT_BOUND        0x40u /**< an integrator of the law at its bound (status) */

/** What twip_ctrl_init says of its settings, CMSIS style (arm_status): 0 or the check that refused them. */
typedef enum {
  TWIP_CTRL_OK = 0,                       /**< set up */
  TWIP_CTRL_ERROR_NULL = -1,              /**< a null pointer: S, config, its law or gains */
  TWIP_CTRL_ERROR_GAIN_NONFINITE = -2,    /**< a gain is NaN or Inf */
  TWIP_CTRL_ERROR_FORM = -3,              /**< a form slot other than TWIP_CTRL_FORM_VALUES (e.g. the
                                               anti-windup off, or the printed 2-RASMC) */
  TWIP_CTRL_ERROR_TORQUE_LIMIT = -4,      /**< torque_limit not finite and > 0 */
  TWIP_CTRL_ERROR_MEASUREMENT_LIMIT = -5, /**< a measurement_limit not > 0 */
  TWIP_CTRL_ERROR_LAW = -6                /**< the law's gains part needs more than TWIP_CTRL_NG values or
                                               gave a non-finite one */
} twip_ctrl_status_t;

/** A generated firmware law in its two parts: gains (k -> g) and step ((x, r, c, g) -> (u, c_next)). */
typedef TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _LAW_T) twip_ctrl_law_t;

/** Settings, read once by twip_ctrl_init. */
typedef struct {
  const twip_ctrl_law_t *law;             /**< e.g. &twip_derived_fw_control_2s_b_law */
  const float *gains;                     /**< k, TWIP_CTRL_NK values in the generated slot order, with the
                                               form slots at the values the laws fix (TWIP_CTRL_FORM_*) */
  float torque_limit;                     /**< |tau_l|, |tau_r| limit [N m], > 0 */
  float measurement_limit[TWIP_CTRL_NX];  /**< |x_i| beyond this is out of range, > 0 (Inf: no limit) */
  uint32_t saturation_periods;            /**< a torque at its limit for more periods in a row than this is
                                               TWIP_CTRL_SATURATION_HELD (0: never) */
} twip_ctrl_config_t;

/** Controller instance: owned by the caller, set up by twip_ctrl_init. */
typedef struct {
  const twip_ctrl_law_t *law;             /**< the generated law */
  float k[TWIP_CTRL_NK];                  /**< gains and control period */
  float g[TWIP_CTRL_NG];                  /**< the law's values of the gains alone (its gains part) */
  float c[TWIP_CTRL_NC];                  /**< controller state (integrators, adaptive gains, ...) */
  float torque_limit;                     /**< [N m] */
  float measurement_limit[TWIP_CTRL_NX];  /**< see twip_ctrl_config_t */
  uint32_t saturation_periods;            /**< see twip_ctrl_config_t */
  uint32_t saturated_for;                 /**< periods in a row with a torque at its limit */
  uint32_t faults;                        /**< flags of the last step */
  uint32_t fault_count;                   /**< steps that turned the motors off since reset */
} twip_ctrl_t;

/** Measured state x: x, y, delta, omega, x_v, v, theta, theta_dot (SI units). */
typedef struct {
  float x[TWIP_CTRL_NX]; /**< state estimate */
} twip_ctrl_measurement_t;

/** Reference: x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot (the slots of TWIP_CTRL_NR). */
typedef struct {
  float r[TWIP_CTRL_NR]; /**< reference pose, velocities and their rates */
} twip_ctrl_reference_t;

/** Output of a step. */
typedef struct {
  float tau[TWIP_CTRL_NU]; /**< wheel torques tau_l, tau_r [N m], finite, within the limit */
  uint32_t faults;         /**< TWIP_CTRL_* flags of this step */
} twip_ctrl_command_t;

/**
 * @brief Set up a controller and reset it.
 * @param[out] S      instance to set up
 * @param[in]  config law, gains and limits (copied; need not outlive the call)
 * @return TWIP_CTRL_OK, or the check that refused the settings (twip_ctrl_status_t; S untouched but
 *         for its g when the law's gains part gave a non-finite value)
 */
twip_ctrl_status_t twip_ctrl_init(twip_ctrl_t *S, const twip_ctrl_config_t *config);

/**
 * @brief Zero the controller state and fault flags (the law's state before its first step).
 * @param[in,out] S instance
 */
void twip_ctrl_reset(twip_ctrl_t *S);

/**
 * @brief One control period: guard the inputs, run the law, saturate.
 * @param[in,out] S           instance (its state advances only when the law ran and gave finite values)
 * @param[in]     measurement measured state
 * @param[in]     reference   reference of this period
 * @param[out]    command     torques and flags; always finite
 */
void twip_ctrl_step(twip_ctrl_t *S, const twip_ctrl_measurement_t *measurement,
                    const twip_ctrl_reference_t *reference, twip_ctrl_command_t *command);

#ifdef __cplusplus
}
#endif

#endif /* TWIP_CTRL_H */
