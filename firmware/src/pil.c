/* Buffers of the processor-in-the-loop harness (twip.simulation.mcu.pil): it writes a step's inputs at
 * these symbols, calls the step with their addresses and reads the outputs back. The sizes are the
 * generated header's (TWIP_PIL_HEADER, macro prefix TWIP_PIL_MACRO); TWIP_PIL_REAL is the law's type. */
#include TWIP_PIL_HEADER

#ifndef TWIP_PIL_REAL
#define TWIP_PIL_REAL float
#endif
#define TWIP_PIL_PASTE_(a, b) a##b
#define TWIP_PIL_PASTE(a, b) TWIP_PIL_PASTE_(a, b)
#define TWIP_PIL_LEN(suffix) TWIP_PIL_PASTE(TWIP_PIL_MACRO, suffix)

TWIP_PIL_REAL twip_pil_x[TWIP_PIL_LEN(_NX)];
TWIP_PIL_REAL twip_pil_r[TWIP_PIL_LEN(_R_LEN)];
TWIP_PIL_REAL twip_pil_c[TWIP_PIL_LEN(_C_LEN)];
TWIP_PIL_REAL twip_pil_k[TWIP_PIL_LEN(_K_LEN)];
TWIP_PIL_REAL twip_pil_u[TWIP_PIL_LEN(_NU)];
TWIP_PIL_REAL twip_pil_c_next[TWIP_PIL_LEN(_C_NEXT_LEN)];
/* The estimator steps' arguments, laid out one after another by the harness (PilEstimators). */
TWIP_PIL_REAL twip_pil_scratch[256];
#ifndef TWIP_PIL_NO_DIAG /* the firmware's laws have none */
TWIP_PIL_REAL twip_pil_diag[TWIP_PIL_LEN(_DIAG_LEN)];
#define TWIP_PIL_DIAG_BUFFER , twip_pil_diag
#else
#define TWIP_PIL_DIAG_BUFFER
#endif

#ifdef TWIP_PIL_NO_DIAG /* the firmware's laws: in two parts, the gains part's values in here */
TWIP_PIL_REAL twip_pil_g[TWIP_PIL_LEN(_G_MAX)];
#define TWIP_PIL_G_BUFFER , twip_pil_g
#else
#define TWIP_PIL_G_BUFFER
#endif

#ifdef TWIP_PIL_RUNTIME
/* The runtime's arguments, for calls of twip_ctrl_init and twip_ctrl_step. */
#include "twip_ctrl.h"
twip_ctrl_config_t twip_pil_config;
twip_ctrl_t twip_pil_ctrl;
twip_ctrl_measurement_t twip_pil_measurement;
twip_ctrl_reference_t twip_pil_reference;
twip_ctrl_command_t twip_pil_command;
/* The loop's (twip_loop_step): its state, settings as flat arrays (twip_loop_init_flat), a frame and
 * the output; the laws by index, in the order of twip.params.names.COMBINATIONS. */
#include "twip_loop.h"
#define TWIP_PIL_LAW(name) &TWIP_CTRL_PASTE(TWIP_CTRL_MODEL_MACRO, _FN)(name)
const twip_ctrl_law_t *const twip_pil_laws[] = {
  TWIP_PIL_LAW(control_p_d_law), TWIP_PIL_LAW(control_p_b_law), TWIP_PIL_LAW(control_s_d_law),
  TWIP_PIL_LAW(control_s_b_law), TWIP_PIL_LAW(control_2s_d_law), TWIP_PIL_LAW(control_2s_b_law),
  TWIP_PIL_LAW(control_stw_direct_law), TWIP_PIL_LAW(control_rasmc_direct_law), TWIP_PIL_LAW(control_l_d_law),
  TWIP_PIL_LAW(control_l_b_law), TWIP_PIL_LAW(control_lqr_direct_law),
};
twip_loop_t twip_pil_loop;
float twip_pil_loop_reals[256];
int32_t twip_pil_loop_integers[8];
twip_loop_frame_t twip_pil_frame;
twip_loop_output_t twip_pil_loop_output;
float *const twip_pil_loop_c = twip_pil_loop.controller.c; /* where the loop's controller state is */
uint32_t *const twip_pil_loop_rejected = &twip_pil_loop.rejected; /* and its count of gated ranges */
#define TWIP_PIL_RUNTIME_BUFFERS , &twip_pil_config, &twip_pil_ctrl, &twip_pil_measurement, &twip_pil_reference, \
                                 &twip_pil_command, &twip_pil_loop, twip_pil_loop_reals, twip_pil_loop_integers, \
                                 &twip_pil_frame, &twip_pil_loop_output, (void *)twip_pil_laws, \
                                 (void *)&twip_pil_loop_c, (void *)&twip_pil_loop_rejected
#else
#define TWIP_PIL_RUNTIME_BUFFERS
#endif

/* The harness runs Reset_Handler (FPU on, .data, .bss) up to here, then calls the steps itself.
 * main refers to the buffers so that --gc-sections keeps them. */
int main(void)
{
  static void *volatile buffers[] = {twip_pil_x, twip_pil_r, twip_pil_c, twip_pil_k, twip_pil_u,
                                     twip_pil_c_next, twip_pil_scratch TWIP_PIL_DIAG_BUFFER TWIP_PIL_G_BUFFER
                                     TWIP_PIL_RUNTIME_BUFFERS};
  (void)buffers[0];
  for (;;) {
    __asm volatile("bkpt #0");
  }
}
