#include "sarm_lockstep.h"

#include <string.h>

static int lib_send(void *user, const fa_frame_t *f)
{
    fa_sarm_lib_t *lib = (fa_sarm_lib_t *)user;
    if (lib->nout >= FA_SARM_LIB_OUT_MAX) {
        lib->dropped++;
        return -1;
    }
    lib->out[lib->nout++] = *f;
    return 0;
}

static int lib_recv(void *user, fa_frame_t *f)
{
    (void)user;
    (void)f;
    return 0; /* frames come through fa_sarm_lib_frame */
}

static uint64_t lib_now(void *user)
{
    return ((const fa_sarm_lib_t *)user)->clock_us;
}

size_t fa_sarm_lib_size(void)
{
    return sizeof(fa_sarm_lib_t);
}

int fa_sarm_lib_init(fa_sarm_lib_t *lib, const fa_table_t *const *tables, uint32_t count, int nominal)
{
    fa_port_t port;
    memset(lib, 0, sizeof *lib);
    port.user = lib;
    port.send = lib_send;
    port.recv = lib_recv;
    port.now_us = lib_now;
    fa_sarm_init(&lib->ctrl, &port, tables, count, 1);
    if (nominal) (void)fa_sarm_set_nominal(&lib->ctrl, 1);
    lib->nout = 0u;
    return (int)lib->ctrl.tables.reason;
}

const char *fa_sarm_lib_reason_name(int reason)
{
    return fa_joint_reason_name((fa_joint_reason_t)reason);
}

int fa_sarm_lib_frame(fa_sarm_lib_t *lib, uint32_t id, uint32_t dlc, const uint8_t data[8])
{
    fa_frame_t f;
    f.id = id;
    f.dlc = (uint8_t)(dlc > 255u ? 255u : dlc);
    memcpy(f.data, data, sizeof f.data);
    lib->nout = 0u;
    return fa_sarm_on_frame(&lib->ctrl, &f);
}

uint32_t fa_sarm_lib_step(fa_sarm_lib_t *lib)
{
    uint64_t release = lib->clock_us;
    lib->nout = 0u;
    fa_sarm_step(&lib->ctrl, release);
    /* the step took no time; the next one is released a period later */
    lib->clock_us += lib->ctrl.period_us != 0u ? lib->ctrl.period_us : 1000u;
    return lib->nout;
}

int fa_sarm_lib_out(const fa_sarm_lib_t *lib, uint32_t i, uint32_t *id, uint8_t *dlc, uint8_t data[8])
{
    if (i >= lib->nout) return -1;
    *id = lib->out[i].id;
    *dlc = lib->out[i].dlc;
    memcpy(data, lib->out[i].data, sizeof lib->out[i].data);
    return 0;
}

uint32_t fa_sarm_lib_dropped(const fa_sarm_lib_t *lib)
{
    return lib->dropped;
}
