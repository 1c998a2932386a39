/* Hooks for the Unity tests under qemu-system-arm with semihosting (--specs=rdimon.specs):
 * open the semihosting stdio handles before main (rdimon's crt0 would, but the images use our
 * start-up), pass main's return value to QEMU as its exit status, and turn a fault into a
 * failing exit instead of a hang. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

void initialise_monitor_handles(void);

void fa_m4_pre_main(void) { initialise_monitor_handles(); }

void fa_m4_exit(int rc)
{
    exit(rc);
}

void fa_m4_fault(uint32_t ipsr)
{
    printf("\nfa_m4: fault, exception %lu\n", (unsigned long)ipsr);
    _Exit(99);
}
