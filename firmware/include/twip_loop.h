/**
 * @file twip_loop.h
 * @brief One control period from a raw sensor frame to motor duties: the loop a vehicle runs and the host
 *        simulation runs through the same C (twip.simulation.sensing.loop), CMSIS-DSP style like
 *        twip_ctrl.h: the caller owns the state, init/reset/step, no heap.
 *
 * A step: clean the frame (non-finite, out-of-range or dropped ranges left out; a non-finite, saturated or
 * stuck gyro axis held at its last good value and not used by the EKF; an accelerometer sample that is
 * not finite or beyond its range skipped; the encoder counters unwrapped from their hardware width and a
 * jump beyond what a wheel can turn in a period held), then the selected estimators (the generated
 * firmware steps of twip.derivation.estimators, with the chi-square gate of the ranges), the controller
 * (twip_ctrl_step: its guards, torque limit and faults) and the motors' torque-to-duty map
 * duty = tau / T_s + w / w_0 at the shaft speed w the encoders counted over the period (on the first
 * frame and after a counter jump, the estimate's), within +-1 (the map the laws' motor line and the
 * plant's DC motor use, twip.derivation.dc_motor). The law's own motor line is the loop's (init checks
 * it), so its anti-windup freezes the integrators on the duty limit as on the drive's torque limit, up to
 * the difference of the encoders' speed and its estimate's (the law sees the estimate);
 * a duty at +-1 is flagged TWIP_CTRL_SATURATED and, held beyond saturation_periods, is the fault
 * TWIP_CTRL_SATURATION_HELD (duties 0, the controller reset), as a torque held at torque_limit is.
 * A fault of the controller gives duty 0. The
 * heading is wrapped to (-pi, pi] before the controller sees it, as is the reference's; the EKF's
 * heading is kept wrapped.
 */
#ifndef TWIP_LOOP_H
#define TWIP_LOOP_H

#include <stdint.h>

#include "twip_ctrl.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TWIP_LOOP_FN(name) TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FN)(name) /**< a generated function */
#define TWIP_LOOP_K_STALL_TORQUE TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _K_MOTOR_STALL_TORQUE) /**< T_s slot of k */
#define TWIP_LOOP_K_DAMPING TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _K_MOTOR_DAMPING) /**< b = T_s / w_0 slot of k */

/** The estimator sets (twip.simulation.sensing.observers.OBSERVER_NAMES but "true"). */
typedef enum {
  TWIP_LOOP_PAPER = 1,         /**< complementary filter, encoders, the three-anchor closed form */
  TWIP_LOOP_LEAST_SQUARES = 2, /**< the same with Gauss-Newton over four ranges */
  TWIP_LOOP_KALMAN = 3         /**< tilt/bias Kalman filter and the EKF of (x, y, delta, v) */
} twip_loop_estimators_t;

/** What the loop says of its frame (twip_loop_output_t::faults, above the controller's flags). */
#define TWIP_LOOP_RANGE_BAD           0x0100u /**< a new range not finite, <= 0 or beyond range_max: left out */
#define TWIP_LOOP_RANGE_REJECTED      0x0200u /**< a range failed the chi-square gate: left out */
#define TWIP_LOOP_GYRO_NONFINITE      0x0400u /**< a gyro axis not finite: its last good value held */
#define TWIP_LOOP_GYRO_SATURATED      0x0800u /**< a gyro axis at or beyond gyro_range: held */
#define TWIP_LOOP_GYRO_STUCK          0x1000u /**< a gyro axis repeating for more than stuck_samples: held */
#define TWIP_LOOP_ACCEL_BAD           0x2000u /**< an accelerometer sample not finite or beyond accel_range */
#define TWIP_LOOP_ENCODER_JUMP        0x4000u /**< a counter moved more than max_counts_per_period: held */
#define TWIP_LOOP_ESTIMATE_NONFINITE  0x8000u /**< an estimate not finite (never seen): the last one held */

/** One period's raw sensor frame, as the drivers read it. */
typedef struct {
  float ranges[4];     /**< UWB ranges A0..A3 [m] (NaN or <= 0: dropped) */
  uint32_t uwb_new;    /**< 1 when the ranges are new this period */
  float gyro[3];       /**< body rates [rad/s] */
  float accel[3];      /**< body specific force [m/s^2] */
  uint32_t imu_new;    /**< 1 when the IMU sample is new this period */
  uint32_t counts[2];  /**< encoder counters (left, right), the low counter_bits bits as the timer holds them */
} twip_loop_frame_t;

/** Settings, read once by twip_loop_init. */
typedef struct {
  twip_ctrl_config_t controller;        /**< the controller's (twip_ctrl_init) */
  twip_loop_estimators_t estimators;    /**< which estimators */
  float x0[TWIP_CTRL_NX];               /**< the known initial state */
  float anchors[12];                    /**< A0..A3 (x, y, z) [m] */
  float tag[2];                         /**< h_tag [m], r [m] */
  float wheels[2];                      /**< r, D [m] */
  float complementary_k[2];             /**< tau [s], dt [s] */
  float kalman_k[4];                    /**< dt, q_theta, q_bias, r_acc */
  float odometry_k[3];                  /**< cpr, dt, tau_v */
  float ekf_k[9];                       /**< dt, q_xy, q_v, var_gyro, var_enc_omega, var_v, var_range,
                                             var_heading, nis_gate */
  float gate[2];                        /**< Gauss-Newton's var_range, nis_gate */
  float tilt_p0[3];                     /**< the tilt Kalman filter's initial (P_tt, P_tb, P_bb) */
  float ekf_p0[4];                      /**< the EKF's initial variances of x, y, delta, v */
  uint32_t counter_bits;                /**< width of the encoder counters, 8..32 */
  float range_max;                      /**< [m] */
  float gyro_range;                     /**< |rate| at or beyond this is saturated [rad/s] */
  float accel_range;                    /**< [m/s^2] */
  uint32_t stuck_samples;               /**< an axis repeating exactly for more new samples than this is stuck */
  uint32_t max_counts_per_period;       /**< a counter step beyond this is a jump */
  float stall_torque;                   /**< the motors' T_s [N m], > 0 */
  float no_load_speed;                  /**< their w_0 [rad/s], > 0 */
  float position_blend;                 /**< paper, least_squares: (x, y) the encoders' dead reckoning pulled
                                             towards each fix by this share a period (2 pi f_c dt, in [0, 1]);
                                             0: the fix as it is */
} twip_loop_config_t;

/** The loop's state: owned by the caller, set up by twip_loop_init. */
typedef struct {
  twip_ctrl_t controller;               /**< the controller and its state */
  twip_loop_config_t config;            /**< a copy of the settings */
  float theta;                          /**< the complementary filter's tilt [rad] */
  float tilt[5];                        /**< the tilt Kalman filter's theta, bias, P */
  float ekf[14];                        /**< the EKF's x, y, delta, v and P */
  float fix[2];                         /**< the last UWB position [m] */
  float blended[2];                     /**< the dead reckoning blended with the fixes (position_blend) [m] */
  float speeds[2];                      /**< the encoders' filtered v, omega */
  float origin[5];                      /**< the odometry's counts_l0, counts_r0 (0), theta_0, x_v0, delta_0 */
  int32_t counts[2];                    /**< counts since the reset, unwrapped */
  int32_t counts_prev[2];               /**< those of the last period */
  uint32_t raw_prev[2];                 /**< the counters as last read */
  float gyro[3];                        /**< the last good gyro sample */
  float gyro_raw[3];                    /**< the last sample as read */
  uint32_t gyro_same[3];                /**< new samples in a row equal to the one before */
  uint32_t started;                     /**< 0 before the first step */
  float x_hat[TWIP_CTRL_NX];            /**< the last estimate */
  uint32_t rejected;                    /**< ranges the gate left out since the reset */
  uint32_t duty_limited_for;            /**< periods in a row with a duty at +-1 */
} twip_loop_t;

/** Output of a step. */
typedef struct {
  float duty[TWIP_CTRL_NU];             /**< the motors' duties (left, right), finite, within +-1 */
  float tau[TWIP_CTRL_NU];              /**< the controller's torques [N m] */
  float x_hat[TWIP_CTRL_NX];            /**< the estimate the controller saw (heading wrapped) */
  uint32_t faults;                      /**< TWIP_CTRL_* and TWIP_LOOP_* flags of this step */
} twip_loop_output_t;

/**
 * @brief Set up the loop and reset it at config->x0.
 * @param[out] S      instance
 * @param[in]  config settings (copied)
 * @return the controller's status (twip_ctrl_init), TWIP_LOOP_ERROR_SETTINGS for the loop's own, or
 *         TWIP_LOOP_ERROR_MOTOR when the law's motor is not the loop's
 */
twip_ctrl_status_t twip_loop_init(twip_loop_t *S, const twip_loop_config_t *config);

/** twip_loop_init's status for a setting of the loop itself (estimator set, widths, motor, not finite). */
#define TWIP_LOOP_ERROR_SETTINGS ((twip_ctrl_status_t)-16)
/** twip_loop_init's status when the law's motor (gains motor_stall_torque, motor_damping) is not the loop's
 * (stall_torque, stall_torque / no_load_speed, within 1e-6 relative: float32 rounding of the quotient).
 * The law's anti-windup freezes its integrators while a torque is on the motor's line, which is the duty
 * limit only with the loop's motor. */
#define TWIP_LOOP_ERROR_MOTOR ((twip_ctrl_status_t)-17)

/**
 * @brief Back to the initial state x0: estimators, controller, counters (read from the first frame).
 * @param[in,out] S instance
 */
void twip_loop_reset(twip_loop_t *S);

/**
 * @brief One period: frame and reference in, duties out.
 * @param[in,out] S         instance
 * @param[in]     frame     this period's sensor frame
 * @param[in]     reference this period's reference (its heading is wrapped here)
 * @param[out]    out       duties, torques, the estimate and the flags; always finite
 */
void twip_loop_step(twip_loop_t *S, const twip_loop_frame_t *frame, const twip_ctrl_reference_t *reference,
                    twip_loop_output_t *out);

/** twip_loop_init from flat arrays (firmware/src/twip_loop_flat.c: the layout). */
twip_ctrl_status_t twip_loop_init_flat(twip_loop_t *S, const twip_ctrl_law_t *law, const float *reals,
                                       const int32_t *integers);

#ifdef __cplusplus
}
#endif

#endif /* TWIP_LOOP_H */
