/* STM32F4 independent watchdog (see iwdg.h). Reference: RM0090 rev 19, section 21.4. */
#include "iwdg.h"

#include <stddef.h>

#define IWDG_CHECK(name, cond) typedef char iwdg_check_##name[(cond) ? 1 : -1]
IWDG_CHECK(sr, offsetof(iwdg_regs_t, sr) == 0x0Cu);

int iwdg_timing(uint32_t bound_us, uint32_t lsi_max_hz, iwdg_timing_t *t)
{
    if (bound_us == 0u || lsi_max_hz == 0u) return -1;
    for (uint32_t pr = 0u; pr <= 6u; ++pr) {
        uint64_t div = 4ull << pr;
        /* counts = ceil(bound_us * lsi / (div * 1e6)) */
        uint64_t counts = ((uint64_t)bound_us * lsi_max_hz + div * 1000000u - 1u) / (div * 1000000u);
        if (counts <= 4096u) {
            t->pr = pr;
            t->rlr = (uint32_t)(counts == 0u ? 0u : counts - 1u);
            return 0;
        }
    }
    return -1;
}

uint32_t iwdg_timeout_us(const iwdg_timing_t *t, uint32_t lsi_hz)
{
    return (uint32_t)(((uint64_t)t->rlr + 1u) * (4ull << t->pr) * 1000000u / lsi_hz);
}

static int wait_idle(volatile iwdg_regs_t *r, uint32_t spin)
{
    while ((r->sr & (IWDG_SR_PVU | IWDG_SR_RVU)) != 0u) {
        if (spin-- == 0u) return -1;
    }
    return 0;
}

int iwdg_start(volatile iwdg_regs_t *r, const iwdg_timing_t *t, uint32_t spin)
{
    r->kr = IWDG_KEY_START;
    r->kr = IWDG_KEY_ACCESS;
    if (wait_idle(r, spin) != 0) return -1;
    r->pr = t->pr & 7u;
    r->rlr = t->rlr & 0xFFFu;
    if (wait_idle(r, spin) != 0) return -1;
    r->kr = IWDG_KEY_RELOAD;
    return 0;
}
