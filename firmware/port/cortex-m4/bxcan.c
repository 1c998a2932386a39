/* STM32F4 bxCAN driver (see bxcan.h). References: RM0090 rev 19, sections 32.7 (bit timing),
 * 32.7.4 (identifier filtering), 32.9 (registers). */
#include "bxcan.h"

#include <stddef.h>

/* Offsets of the register map (RM0090 table 184), checked at compile time. */
#define BXCAN_CHECK(name, cond) typedef char bxcan_check_##name[(cond) ? 1 : -1]
BXCAN_CHECK(btr, offsetof(bxcan_regs_t, btr) == 0x01Cu);
BXCAN_CHECK(tx, offsetof(bxcan_regs_t, tx) == 0x180u);
BXCAN_CHECK(rx, offsetof(bxcan_regs_t, rx) == 0x1B0u);
BXCAN_CHECK(fmr, offsetof(bxcan_regs_t, fmr) == 0x200u);
BXCAN_CHECK(fa1r, offsetof(bxcan_regs_t, fa1r) == 0x21Cu);
BXCAN_CHECK(fb, offsetof(bxcan_regs_t, fb) == 0x240u);
BXCAN_CHECK(size, sizeof(bxcan_regs_t) == 0x320u);

#define BXCAN_BANKS 14u /* CAN1's share with the reset CAN2SB */

/* Keep the compiler from moving the ring's frame stores past the index update. */
#define BXCAN_BARRIER() __asm__ volatile("" ::: "memory")

int bxcan_timing(uint32_t pclk_hz, uint32_t bitrate, bxcan_timing_t *t)
{
    int best = -1;
    uint32_t best_dev = 0xFFFFFFFFu;
    if (bitrate == 0u) return -1;
    for (uint32_t tq = 25u; tq >= 8u; --tq) {
        uint32_t per_bit = bitrate * tq;
        if (per_bit / tq != bitrate || pclk_hz % per_bit != 0u) continue;
        uint32_t presc = pclk_hz / per_bit;
        if (presc < 1u || presc > 1024u) continue;
        /* sample point after 1 + bs1 quanta; aim at 87.5 % (in per-mille to stay integral) */
        uint32_t bs2 = (tq * 125u + 500u) / 1000u;
        if (bs2 < 1u) bs2 = 1u;
        if (bs2 > 8u) bs2 = 8u;
        uint32_t bs1 = tq - 1u - bs2;
        if (bs1 < 1u || bs1 > 16u) continue;
        uint32_t sp = 1000u * (1u + bs1) / tq;
        uint32_t dev = sp > 875u ? sp - 875u : 875u - sp;
        if (dev < best_dev) {
            best_dev = dev;
            t->prescaler = presc;
            t->bs1 = bs1;
            t->bs2 = bs2;
            t->sjw = bs2 < 4u ? bs2 : 4u;
            best = 0;
        }
    }
    return best;
}

uint32_t bxcan_btr(const bxcan_timing_t *t)
{
    return ((t->sjw - 1u) << 24) | ((t->bs2 - 1u) << 20) | ((t->bs1 - 1u) << 16) |
           (t->prescaler - 1u);
}

void bxcan_pack(const fa_frame_t *f, bxcan_mailbox_t *m)
{
    uint32_t ir;
    if (f->id & FA_FRAME_EXT) ir = ((f->id & 0x1FFFFFFFu) << 3) | BXCAN_IR_IDE;
    else ir = (f->id & 0x7FFu) << 21;
    if (f->id & FA_FRAME_RTR) ir |= BXCAN_IR_RTR;
    m->ir = ir;
    m->dtr = f->dlc & 0xFu;
    m->dlr = (uint32_t)f->data[0] | ((uint32_t)f->data[1] << 8) | ((uint32_t)f->data[2] << 16) |
             ((uint32_t)f->data[3] << 24);
    m->dhr = (uint32_t)f->data[4] | ((uint32_t)f->data[5] << 8) | ((uint32_t)f->data[6] << 16) |
             ((uint32_t)f->data[7] << 24);
}

void bxcan_unpack(const bxcan_mailbox_t *m, fa_frame_t *f)
{
    if (m->ir & BXCAN_IR_IDE) f->id = ((m->ir >> 3) & 0x1FFFFFFFu) | FA_FRAME_EXT;
    else f->id = (m->ir >> 21) & 0x7FFu;
    if (m->ir & BXCAN_IR_RTR) f->id |= FA_FRAME_RTR;
    f->dlc = (uint8_t)(m->dtr & 0xFu);
    if (f->dlc > 8u) f->dlc = 8u; /* DLC 9..15 means 8 data bytes in classic CAN */
    for (unsigned k = 0; k < 4u; ++k) {
        f->data[k] = (uint8_t)(m->dlr >> (8u * k));
        f->data[4u + k] = (uint8_t)(m->dhr >> (8u * k));
    }
}

/* 16-bit filter word of a standard data-frame id: STID[10:0] at bits 15..5, RTR = IDE = 0. */
static uint32_t filter16(uint16_t id) { return ((uint32_t)id & 0x7FFu) << 5; }

static int wait_msr(volatile bxcan_regs_t *can, uint32_t mask, uint32_t want, uint32_t spin)
{
    while ((can->msr & mask) != want) {
        if (spin-- == 0u) return -1;
    }
    return 0;
}

int bxcan_init(volatile bxcan_regs_t *can, const bxcan_timing_t *t, const uint16_t *ids,
               size_t n, uint32_t spin)
{
    if (t->prescaler < 1u || t->prescaler > 1024u || t->bs1 < 1u || t->bs1 > 16u ||
        t->bs2 < 1u || t->bs2 > 8u || t->sjw < 1u || t->sjw > 4u)
        return -1;
    if (n == 0u || n > 4u * BXCAN_BANKS) return -4;

    /* leave sleep, request initialisation */
    can->mcr = (can->mcr & ~BXCAN_MCR_SLEEP) | BXCAN_MCR_INRQ;
    if (wait_msr(can, BXCAN_MSR_INAK | BXCAN_MSR_SLAK, BXCAN_MSR_INAK, spin) != 0) return -2;

    /* automatic bus-off recovery and retransmission, FIFO overrun keeps the old messages,
     * TX order by identifier (the lower id, COMMAND, goes first) */
    can->mcr = BXCAN_MCR_INRQ | BXCAN_MCR_ABOM | BXCAN_MCR_RFLM;
    can->btr = bxcan_btr(t);

    /* identifier list, dual 16-bit scale: four ids per bank; unused slots repeat the last id */
    can->fmr |= BXCAN_FMR_FINIT;
    uint32_t banks = (uint32_t)((n + 3u) / 4u), mask = (1u << banks) - 1u;
    can->fa1r &= ~mask;
    for (uint32_t b = 0; b < banks; ++b) {
        uint32_t w[4];
        for (uint32_t k = 0; k < 4u; ++k) {
            size_t i = 4u * b + k;
            w[k] = filter16(ids[i < n ? i : n - 1u]);
        }
        can->fb[b].fr1 = w[0] | (w[1] << 16);
        can->fb[b].fr2 = w[2] | (w[3] << 16);
    }
    can->fm1r |= mask;
    can->fs1r &= ~mask;
    can->ffa1r &= ~mask;
    can->fa1r |= mask;
    can->fmr &= ~BXCAN_FMR_FINIT;

    can->ier = BXCAN_IER_FMPIE0;
    can->mcr &= ~BXCAN_MCR_INRQ;
    if (wait_msr(can, BXCAN_MSR_INAK, 0u, spin) != 0) return -3;
    return 0;
}

int bxcan_send(volatile bxcan_regs_t *can, const fa_frame_t *f)
{
    if ((f->id & FA_FRAME_ERR) || f->dlc > 8u) return -2;
    uint32_t tsr = can->tsr;
    for (unsigned k = 0; k < 3u; ++k) {
        if (!(tsr & (BXCAN_TSR_TME0 << k))) continue;
        bxcan_mailbox_t m;
        bxcan_pack(f, &m);
        can->tx[k].dtr = m.dtr;
        can->tx[k].dlr = m.dlr;
        can->tx[k].dhr = m.dhr;
        can->tx[k].ir = m.ir | BXCAN_IR_TXRQ; /* last: this write starts the transmission */
        return 0;
    }
    return -1;
}

void bxcan_rx_isr(volatile bxcan_regs_t *can, bxcan_ring_t *ring)
{
    if (can->rf0r & BXCAN_RF0R_FOVR) {
        ring->dropped++;
        can->rf0r = BXCAN_RF0R_FOVR; /* rc_w1: writing 1 clears */
    }
    /* at most the three messages pending now; one arriving meanwhile re-raises the interrupt */
    for (uint32_t pending = can->rf0r & BXCAN_RF0R_FMP; pending > 0u; --pending) {
        bxcan_mailbox_t m;
        m.ir = can->rx[0].ir;
        m.dtr = can->rx[0].dtr;
        m.dlr = can->rx[0].dlr;
        m.dhr = can->rx[0].dhr;
        can->rf0r = BXCAN_RF0R_RFOM; /* release the output mailbox */
        uint32_t head = ring->head;
        if (head - ring->tail >= BXCAN_RING) {
            ring->dropped++;
            continue;
        }
        bxcan_unpack(&m, &ring->frame[head % BXCAN_RING]);
        BXCAN_BARRIER();
        ring->head = head + 1u;
    }
}

int bxcan_recv(volatile bxcan_regs_t *can, bxcan_ring_t *ring, fa_frame_t *f)
{
    uint32_t tail = ring->tail;
    if (tail != ring->head) {
        BXCAN_BARRIER();
        *f = ring->frame[tail % BXCAN_RING];
        BXCAN_BARRIER();
        ring->tail = tail + 1u;
        return 1;
    }
    return (can->esr & BXCAN_ESR_BOFF) ? -1 : 0;
}
