/* The STM32F4 image's main loop and its smoke-test hook. */
#ifndef FLEXARM_M4_IMAGE_H
#define FLEXARM_M4_IMAGE_H

#include <stdint.h>

#include "controller.h"

/* What main knows about the hardware it brought up. */
typedef struct {
    int can_rc;               /* bxcan_init: 0 or its negative code */
    uint32_t core_hz, apb1_hz;
    uint32_t steps;           /* control steps run */
    uint32_t ticks;           /* SysTick periods elapsed */
    uint64_t now_us;          /* the port clock at the report */
    uint32_t last_step_counts; /* SysTick counts of the last poll + step (0: it overran) */
    int iwdg_reset;           /* this boot followed an IWDG reset */
    int iwdg_rc;              /* iwdg_timing / iwdg_start: 0 or -1 */
    uint32_t iwdg_pr, iwdg_rlr; /* the IWDG timing programmed */
} fa_m4_status_t;

/* Smoke build only (-DFA_M4_SMOKE_STEPS=N, smoke.c). A scripted host stands in for the bus
 * that QEMU lacks: fa_m4_smoke_step before each poll (steps run so far), fa_m4_smoke_recv
 * ahead of the bxCAN ring (1: a frame), fa_m4_smoke_sent sees every frame the core sends.
 * fa_m4_smoke is called once after N steps and does not return (reports, exits QEMU). */
void fa_m4_smoke_step(uint32_t steps);
int fa_m4_smoke_recv(fa_frame_t *f);
void fa_m4_smoke_sent(const fa_frame_t *f);
void fa_m4_smoke(const fa_ctrl_t *c, const fa_m4_status_t *s);

#endif
