/* SocketCAN transport of the Linux port: a CAN_RAW socket bound to one interface (can0, vcan0),
 * frames mapped one to one onto fa_frame_t (the id flags are SocketCAN's). */
#ifndef FLEXARM_LINUX_SOCKETCAN_H
#define FLEXARM_LINUX_SOCKETCAN_H

#include "port.h"

typedef struct {
    int fd;
    unsigned long tx_errors;
} fa_socketcan_t;

/* Open and bind; returns 0, or -1 with errno set (no CAN in the kernel: EAFNOSUPPORT). */
int fa_socketcan_open(fa_socketcan_t *s, const char *ifname);
void fa_socketcan_close(fa_socketcan_t *s);

/* fa_port_t callbacks (user = fa_socketcan_t *): non-blocking send and receive. */
int fa_socketcan_send(void *user, const fa_frame_t *frame);
int fa_socketcan_recv(void *user, fa_frame_t *frame);

/* Wait until a frame can be read or timeout_ms passes; 1 readable, 0 timeout or signal. */
int fa_socketcan_wait(fa_socketcan_t *s, int timeout_ms);

#endif
