#include "supervisor.h"

void fa_sup_boot(fa_supervisor_t *s, fa_fault_t table_fault)
{
    s->state = FA_STATE_BOOT;
    s->fault = FA_FAULT_NONE;
    s->mode = FA_MODE_BOTH;
    if (table_fault != FA_FAULT_NONE) {
        fa_sup_fault(s, table_fault);
    } else {
        s->state = FA_STATE_IDLE;
    }
}

int fa_sup_request(fa_supervisor_t *s, fa_request_t req, uint32_t mode, int can_arm,
                   int cause_gone)
{
    switch (req) {
    case FA_REQ_ARM:
        if (s->state != FA_STATE_IDLE || !can_arm) return 0;
        s->state = FA_STATE_ARMED;
        return 1;
    case FA_REQ_START:
        if (s->state != FA_STATE_ARMED) return 0;
        s->state = FA_STATE_RUNNING;
        return 1;
    case FA_REQ_STOP:
        if (s->state != FA_STATE_ARMED && s->state != FA_STATE_RUNNING
            && s->state != FA_STATE_DONE) return 0;
        s->state = FA_STATE_IDLE;
        return 1;
    case FA_REQ_CLEAR_FAULT:
        if (s->state != FA_STATE_FAULT || !cause_gone) return 0;
        s->state = FA_STATE_IDLE;
        s->fault = FA_FAULT_NONE;
        return 1;
    case FA_REQ_SET_MODE:
        if (s->state != FA_STATE_IDLE && s->state != FA_STATE_ARMED) return 0;
        if (mode < (uint32_t)FA_MODE_FEEDFORWARD || mode > (uint32_t)FA_MODE_IDENT) return 0;
        s->mode = (fa_mode_t)mode;
        return 1;
    case FA_REQ_NONE:
    default:
        return 0;
    }
}

void fa_sup_fault(fa_supervisor_t *s, fa_fault_t cause)
{
    if (s->state != FA_STATE_FAULT) s->fault = cause;
    s->state = FA_STATE_FAULT;
}

void fa_sup_finish(fa_supervisor_t *s)
{
    if (s->state == FA_STATE_RUNNING) s->state = FA_STATE_DONE;
}

int fa_sup_active(const fa_supervisor_t *s)
{
    return s->state == FA_STATE_ARMED || fa_sup_driving(s);
}

int fa_sup_driving(const fa_supervisor_t *s)
{
    return s->state == FA_STATE_RUNNING || s->state == FA_STATE_DONE;
}
