/* Port interface of the firmware core: the application supplies frame I/O and a monotonic
 * clock through these function pointers (after libcanard), so the core has no OS calls. */
#ifndef FLEXARM_PORT_H
#define FLEXARM_PORT_H

#include <stdint.h>

#define FA_FRAME_EXT 0x80000000u /* extended (29-bit) id flag, as SocketCAN's CAN_EFF_FLAG */
#define FA_FRAME_RTR 0x40000000u /* remote request flag, as CAN_RTR_FLAG                    */
#define FA_FRAME_ERR 0x20000000u /* error frame flag, as CAN_ERR_FLAG                       */

/* One classic CAN frame: id (11-bit, plus the flags above), length 0..8, payload. */
typedef struct {
    uint32_t id;
    uint8_t dlc;
    uint8_t data[8];
} fa_frame_t;

typedef struct {
    void *user;                                            /* passed back to every call      */
    int (*send)(void *user, const fa_frame_t *frame);      /* 0 sent, < 0 dropped            */
    int (*recv)(void *user, fa_frame_t *frame);            /* 1 got a frame, 0 none, < 0 err */
    uint64_t (*now_us)(void *user);                        /* monotonic microseconds         */
} fa_port_t;

#endif
