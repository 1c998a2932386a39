/* Register-level driver of the STM32F4 bxCAN (RM0090, ch. 32): CAN1 init with bit timing,
 * identifier-list filters into RX FIFO0, transmit through the three TX mailboxes, receive from
 * FIFO0 into a software ring (filled by the FIFO0 interrupt, emptied by the core's recv).
 *
 * Every function takes the register block, so the host tests run them on a RAM image of it;
 * the frame type is the core's fa_frame_t (port.h). */
#ifndef FLEXARM_BXCAN_H
#define FLEXARM_BXCAN_H

#include <stddef.h>
#include <stdint.h>

#include "port.h"

typedef struct {
    uint32_t ir, dtr, dlr, dhr; /* identifier, length (+time stamp), data low, data high */
} bxcan_mailbox_t;

typedef struct {
    uint32_t fr1, fr2;
} bxcan_filter_bank_t;

typedef struct {
    uint32_t mcr;          /* 0x000 master control    */
    uint32_t msr;          /* 0x004 master status     */
    uint32_t tsr;          /* 0x008 transmit status   */
    uint32_t rf0r;         /* 0x00C receive FIFO 0    */
    uint32_t rf1r;         /* 0x010 receive FIFO 1    */
    uint32_t ier;          /* 0x014 interrupt enable  */
    uint32_t esr;          /* 0x018 error status      */
    uint32_t btr;          /* 0x01C bit timing        */
    uint32_t reserved0[88];
    bxcan_mailbox_t tx[3]; /* 0x180 */
    bxcan_mailbox_t rx[2]; /* 0x1B0 */
    uint32_t reserved1[12];
    uint32_t fmr;          /* 0x200 filter master     */
    uint32_t fm1r;         /* 0x204 filter mode (1 = list)          */
    uint32_t reserved2;
    uint32_t fs1r;         /* 0x20C filter scale (0 = dual 16-bit)  */
    uint32_t reserved3;
    uint32_t ffa1r;        /* 0x214 filter FIFO assignment (0 = FIFO0) */
    uint32_t reserved4;
    uint32_t fa1r;         /* 0x21C filter activation */
    uint32_t reserved5[8];
    bxcan_filter_bank_t fb[28]; /* 0x240 */
} bxcan_regs_t;

#define BXCAN1 ((volatile bxcan_regs_t *)(uintptr_t)0x40006400u)

/* MCR */
#define BXCAN_MCR_INRQ  (1u << 0)
#define BXCAN_MCR_SLEEP (1u << 1)
#define BXCAN_MCR_TXFP  (1u << 2)
#define BXCAN_MCR_RFLM  (1u << 3)
#define BXCAN_MCR_NART  (1u << 4)
#define BXCAN_MCR_AWUM  (1u << 5)
#define BXCAN_MCR_ABOM  (1u << 6)
/* MSR */
#define BXCAN_MSR_INAK  (1u << 0)
#define BXCAN_MSR_SLAK  (1u << 1)
/* TSR: TMEk (mailbox k empty) at bit 26 + k */
#define BXCAN_TSR_TME0  (1u << 26)
/* RF0R */
#define BXCAN_RF0R_FMP  (3u << 0)
#define BXCAN_RF0R_FULL (1u << 3)
#define BXCAN_RF0R_FOVR (1u << 4)
#define BXCAN_RF0R_RFOM (1u << 5)
/* IER */
#define BXCAN_IER_FMPIE0 (1u << 1)
/* ESR */
#define BXCAN_ESR_BOFF  (1u << 2)
/* FMR */
#define BXCAN_FMR_FINIT (1u << 0)
/* TIR / RIR */
#define BXCAN_IR_TXRQ   (1u << 0)
#define BXCAN_IR_RTR    (1u << 1)
#define BXCAN_IR_IDE    (1u << 2)

/* Bit timing: prescaler and segments (in time quanta) for bitrate from the APB1 clock. */
typedef struct {
    uint32_t prescaler; /* 1..1024 */
    uint32_t bs1;       /* 1..16 tq, propagation + phase 1 */
    uint32_t bs2;       /* 1..8 tq */
    uint32_t sjw;       /* 1..4 tq */
} bxcan_timing_t;

/* Exact timing for `bitrate` from `pclk_hz` (8..25 tq per bit, sample point nearest 87.5 %,
 * CiA 301's recommendation). Returns 0, or -1 when no prescaler gives the bitrate exactly. */
int bxcan_timing(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing_t *t);

/* BTR register value of a timing (loopback/silent off). */
uint32_t bxcan_btr(const bxcan_timing_t *t);

/* Software receive ring, one producer (the FIFO0 interrupt), one consumer (recv). */
#define BXCAN_RING 32u /* power of two */
typedef struct {
    fa_frame_t frame[BXCAN_RING];
    volatile uint32_t head, tail; /* head: written by the interrupt, tail: by the reader */
    volatile uint32_t dropped;    /* frames lost: ring full or hardware FIFO overrun */
} bxcan_ring_t;

/* Enter initialisation, set options and timing, program list filters that accept exactly
 * the `n` standard ids (n <= 4 * 14) into FIFO0, enable the FIFO0 interrupt and leave
 * initialisation. `spin` bounds every wait on the hardware (loop iterations). Returns 0, or a
 * negative code: -1 bad timing, -2 no init acknowledge, -3 no leave-init acknowledge (bus not
 * idle or not connected), -4 too many ids. */
int bxcan_init(volatile bxcan_regs_t *can, const bxcan_timing_t *t, const uint16_t *ids,
               size_t n, uint32_t spin);

/* Queue one frame in an empty TX mailbox: 0 queued, -1 all three mailboxes busy,
 * -2 not sendable (error frame or DLC > 8). */
int bxcan_send(volatile bxcan_regs_t *can, const fa_frame_t *f);

/* Move every pending FIFO0 message into the ring (FIFO0 interrupt handler body). */
void bxcan_rx_isr(volatile bxcan_regs_t *can, bxcan_ring_t *ring);

/* Next received frame: 1 got one, 0 none, -1 the controller is bus-off. */
int bxcan_recv(volatile bxcan_regs_t *can, bxcan_ring_t *ring, fa_frame_t *f);

/* Mailbox words of a frame and back (the layout of TIR/TDTR/TDLR/TDHR and RIR/RDTR/...). */
void bxcan_pack(const fa_frame_t *f, bxcan_mailbox_t *m);
void bxcan_unpack(const bxcan_mailbox_t *m, fa_frame_t *f);

#endif
