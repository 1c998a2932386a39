/* Benchmark driver for instructions per control step (valgrind --tool=callgrind with
 * --toggle-collect=fa_step --toggle-collect=fa_on_frame): the closed loop of test_loop.c on
 * the fixture's N-mode model, LOOP mode (or IDENT: excitation table, hold), for a given
 * number of steps.
 *   bench_step STEPS MODES [loop|ident]   (MODES = 1 or 2) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fixture.h"

static fx_set_t set;
static fa_ctrl_t ctrl;
static fx_port_t io;
static fx_plant_t plant;

int main(int argc, char **argv)
{
    fx_params_t p;
    fa_port_t port;
    fa_frame_t f;
    long steps = argc > 1 ? atol(argv[1]) : 2000;
    int ident = argc > 3 && strcmp(argv[3], "ident") == 0;
    fx_default_params(&p);
    p.modes = argc > 2 ? atoi(argv[2]) : 2;
    if (p.modes < 1 || p.modes > 2 || steps < 1 || (argc > 3 && !ident && strcmp(argv[3], "loop") != 0)) return 2;
    if (ident) p.ident_periods = (double)(steps / (long)p.ident_rows + 1); /* excitation throughout */
    fx_build(&set, &p);
    port = fx_port_make(&io);
    fa_init(&ctrl, &port, set.list, FA_TABLE_COUNT, 0);
    fx_plant_init(&plant, &set);
    fx_plant_sensors(&plant, &f);
    (void)fa_on_frame(&ctrl, &f);
    fx_request(&ctrl, &io, FA_REQ_SET_MODE, ident ? FA_MODE_IDENT : FA_MODE_LOOP);
    fx_request(&ctrl, &io, FA_REQ_ARM, 0);
    fx_request(&ctrl, &io, FA_REQ_START, 0);
    for (long k = 0; k < steps; ++k) fx_loop_step(&ctrl, &io, &plant);
    printf("bench_step: steps=%ld modes=%d mode=%s state=%d fault=%d\n", steps, p.modes, ident ? "ident" : "loop",
           ctrl.sup.state, ctrl.sup.fault);
    return ctrl.sup.state == FA_STATE_FAULT;
}
