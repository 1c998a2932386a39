#define _DEFAULT_SOURCE /* struct ifreq, SIOCGIFINDEX */
#include "socketcan.h"

#include <errno.h>
#include <net/if.h>
#include <poll.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

int fa_socketcan_open(fa_socketcan_t *s, const char *ifname)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    s->fd = -1;
    s->tx_errors = 0;
    if (strlen(ifname) >= sizeof ifr.ifr_name) {
        errno = ENAMETOOLONG;
        return -1;
    }
    s->fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s->fd < 0) return -1;
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname));
    if (ioctl(s->fd, SIOCGIFINDEX, &ifr) < 0) goto fail;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s->fd, (struct sockaddr *)&addr, sizeof addr) < 0) goto fail;
    return 0;
fail:
    {
        int e = errno;
        close(s->fd);
        s->fd = -1;
        errno = e;
    }
    return -1;
}

void fa_socketcan_close(fa_socketcan_t *s)
{
    if (s->fd >= 0) close(s->fd);
    s->fd = -1;
}

int fa_socketcan_send(void *user, const fa_frame_t *frame)
{
    fa_socketcan_t *s = (fa_socketcan_t *)user;
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = frame->id; /* FA_FRAME_* flags are CAN_EFF/RTR/ERR_FLAG */
    cf.can_dlc = frame->dlc > 8u ? 8u : frame->dlc;
    memcpy(cf.data, frame->data, cf.can_dlc);
    if (send(s->fd, &cf, sizeof cf, MSG_DONTWAIT) != (ssize_t)sizeof cf) {
        s->tx_errors++;
        return -1;
    }
    return 0;
}

int fa_socketcan_recv(void *user, fa_frame_t *frame)
{
    fa_socketcan_t *s = (fa_socketcan_t *)user;
    struct can_frame cf;
    ssize_t n = recv(s->fd, &cf, sizeof cf, MSG_DONTWAIT);
    if (n < 0) return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
    if (n != (ssize_t)sizeof cf) return 0; /* CAN FD or truncated: not a classic frame */
    frame->id = cf.can_id;
    frame->dlc = cf.can_dlc;
    memset(frame->data, 0, sizeof frame->data);
    memcpy(frame->data, cf.data, cf.can_dlc > 8u ? 8u : cf.can_dlc);
    return 1;
}

int fa_socketcan_wait(fa_socketcan_t *s, int timeout_ms)
{
    struct pollfd p;
    p.fd = s->fd;
    p.events = POLLIN;
    p.revents = 0;
    return poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN) != 0;
}
