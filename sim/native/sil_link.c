/*
 * sil_link: FirmwareProcess.exchange() and BusServer (sim/sil.py) in C
 * (sil_link.h). Each step names what it mirrors there.
 */
#define _POSIX_C_SOURCE 200809L
#include "sil_link.h"

#include <errno.h>
#include <poll.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>

#include "ciqr_crc.h"

/* The link's framing, as sim/sil.py reads it (frame_head, split_frames). */
#define HEADER_LEN 5u
#define CRC_LEN 2u
#define TYPE_ACK 0x80u
#define TYPE_TIME_STEP 0x22u
#define ANSWER_TYPES_MAX 0xBFu /* 0xC0.. are unsolicited */
#define FLAG_ACK_REQ 0x01u

size_t xsl_process_size(void) { return sizeof(xsl_process_t); }

static double monotonic_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* COBS-decode one chunk (no 0x00 in it) as framing._cobs_unstuff does, into
 * @p raw (@p cap bytes kept, the length counted on). Returns the decoded
 * length, or -1 if a block is cut short (cobs_decode raises). */
static long unstuff(const uint8_t *c, size_t n, uint8_t *raw, size_t cap)
{
    size_t i = 0u, len = 0u;
    int pending_zero = 0;
    while (i < n) {
        const size_t code = c[i++];
        if (pending_zero) {
            if (len < cap) {
                raw[len] = 0u;
            }
            len++;
        }
        const size_t want = code - 1u;
        if (n - i < want) {
            return -1;
        }
        for (size_t k = 0u; k < want; k++, len++) {
            if (len < cap) {
                raw[len] = c[i + k];
            }
        }
        i += want;
        pending_zero = code != 0xFFu;
    }
    return (long)len;
}

typedef struct {
    uint8_t type, flags;
    uint16_t seq;
    uint32_t advance_us; /* a TIME_STEP's (0 if its payload is short) */
} head_t;

/* frame_head(): (type, flags, seq) of one frame without its 0x00; 0 if it is none. */
static int frame_head(const uint8_t *c, size_t n, head_t *h)
{
    uint8_t raw[HEADER_LEN + 4u];
    if (n == 0u) {
        return 0;
    }
    long len = unstuff(c, n, raw, sizeof raw);
    if (len < (long)(HEADER_LEN + CRC_LEN)) {
        return 0;
    }
    h->type = raw[1];
    h->flags = raw[2];
    h->seq = (uint16_t)(raw[3] | raw[4] << 8);
    h->advance_us = len >= (long)(HEADER_LEN + 4u) ? (uint32_t)raw[5] | (uint32_t)raw[6] << 8 |
                                                         (uint32_t)raw[7] << 16 | (uint32_t)raw[8] << 24
                                                   : 0u;
    return 1;
}

typedef xsl_owed_t owed_t;

static long owed_find(const owed_t *o, uint16_t seq)
{
    for (size_t i = 0u; i < o->n; i++) {
        if (o->seq[i] == seq) {
            return (long)i;
        }
    }
    return -1;
}

static int send_all(int fd, const uint8_t *data, size_t len)
{
    while (len > 0u) {
        ssize_t sent = send(fd, data, len, MSG_NOSIGNAL);
        if (sent < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                struct pollfd pfd = {fd, POLLOUT, 0};
                (void)poll(&pfd, 1, 500);
                continue;
            }
            if (errno == EINTR) {
                continue;
            }
            return -1;
        }
        data += sent;
        len -= (size_t)sent;
    }
    return 0;
}

/* BusServer.serve_readable(): what the firmware wrote, to the bus; its answer back. 0, or 1 if the peer closed. */
static int serve_bus(xsl_process_t *p, double now_s)
{
    ssize_t got = recv(p->bus_fd, p->bus_in, sizeof p->bus_in, 0);
    if (got < 0) {
        return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ? 0 : 1;
    }
    if (got == 0) {
        return 1;
    }
    const double free_s = xlb_wire_free_s(p->bank);
    xlb_write(p->bank, p->bus_in, (size_t)got, now_s > free_s ? now_s : free_s);
    p->bus_writes++;
    p->bus_bytes_written += (uint64_t)got;
    size_t out = xlb_read(p->bank, true, 0.0, p->reply, sizeof p->reply);
    if (out > 0u) {
        p->bus_reads++;
        p->bus_bytes_read += out;
        if (send_all(p->bus_fd, p->reply, out) != 0) {
            return 1;
        }
    }
    return 0;
}

/* BusServer.drain(): serve what is already queued, without waiting. */
static void drain_bus(xsl_process_t *p, double now_s)
{
    for (;;) {
        struct pollfd pfd = {p->bus_fd, POLLIN, 0};
        if (poll(&pfd, 1, 0) <= 0 || serve_bus(p, now_s) != 0) {
            return;
        }
    }
}

/* A frame (without its 0x00) that is the ACK of a TIME_STEP of @p steps:
 * 1 (its err in *err), else 0. The decoder's checks: COBS, length, CRC. */
static int step_ack(const uint8_t *c, size_t n, const owed_t *steps, uint8_t *err)
{
    uint8_t raw[HEADER_LEN + 6u + CRC_LEN];
    if (n == 0u || n > sizeof raw + 2u || unstuff(c, n, raw, sizeof raw) != (long)sizeof raw) {
        return 0;
    }
    const uint16_t crc = (uint16_t)(raw[sizeof raw - 2u] | raw[sizeof raw - 1u] << 8);
    if (ciqr_crc16_ccitt(CIQR_CRC16_INIT, raw, sizeof raw - CRC_LEN) != crc || raw[1] != TYPE_ACK ||
        raw[HEADER_LEN] != TYPE_TIME_STEP || owed_find(steps, (uint16_t)(raw[3] | raw[4] << 8)) < 0) {
        return 0;
    }
    *err = raw[HEADER_LEN + 1u];
    return 1;
}

static size_t fail(xsl_process_t *p, int error)
{
    p->error = error;
    return 0u;
}

static size_t exchange(xsl_process_t *p, const uint8_t *in, size_t len, uint8_t *out, size_t cap, int strict,
                       int take_step_acks)
{
    owed_t *const po = &p->owed, *const ps = &p->steps;
    p->error = XSL_OK;
    po->n = ps->n = 0u;
    /* The frames that want an answer: requests, and stream frames with ACK_REQ. */
    for (size_t start = 0u; start < len;) {
        const uint8_t *zero = memchr(in + start, 0, len - start);
        size_t end = zero != NULL ? (size_t)(zero - in) : len;
        head_t h;
        if (frame_head(in + start, end - start, &h) &&
            ((h.type < 0x20u || h.type > 0x22u) || (h.flags & FLAG_ACK_REQ) != 0u)) {
            const uint32_t advance = h.type == TYPE_TIME_STEP ? h.advance_us : 0u;
            long i = owed_find(po, h.seq);
            if (i < 0) {
                if (po->n == XSL_MAX_OWED) {
                    return fail(p, XSL_OVERFLOW);
                }
                i = (long)po->n++;
                po->seq[i] = h.seq;
            }
            po->advance[i] = advance;
        }
        start = end + 1u;
    }
    for (size_t i = 0u; i < po->n; i++) {
        if (po->advance[i] != 0u) {
            ps->seq[ps->n] = po->seq[i];
            ps->advance[ps->n++] = po->advance[i];
        }
    }
    if (len > 0u && send_all(p->link_fd, in, len) != 0) {
        return fail(p, XSL_LINK_GONE);
    }
    const double now_s = p->now_s != NULL ? *p->now_s : 0.0;
    const double deadline = monotonic_s() + p->timeout_s;
    size_t scanned = 0u, frames_end = 0u; /* rx[0, frames_end): whole frames; scanned up to there */
    for (;;) {
        /* split_frames(): the whole frames received, each answer ticked off. */
        for (size_t i = scanned; i < p->rx_len; i++) {
            if (p->rx[i] != 0u) {
                continue;
            }
            head_t h;
            if (frame_head(p->rx + frames_end, i - frames_end, &h) && h.type <= ANSWER_TYPES_MAX) {
                long k = owed_find(po, h.seq);
                if (k >= 0) {
                    if (owed_find(ps, h.seq) >= 0) {
                        p->time_us += po->advance[k];
                    }
                    po->seq[k] = po->seq[po->n - 1u];
                    po->advance[k] = po->advance[po->n - 1u];
                    po->n--;
                }
            }
            frames_end = i + 1u;
        }
        scanned = p->rx_len;
        if (po->n == 0u) {
            break;
        }
        const double left = deadline - monotonic_s();
        if (left <= 0.0) {
            if (strict) {
                return fail(p, XSL_TIMEOUT);
            }
            break;
        }
        struct pollfd fds[2] = {{p->link_fd, POLLIN, 0}, {p->bus_fd, POLLIN, 0}};
        int timeout_ms = left < 0.5 ? (int)(left * 1000.0) + 1 : 500;
        int ready = poll(fds, 2, timeout_ms);
        if (ready < 0) {
            if (errno == EINTR) {
                continue;
            }
            return fail(p, XSL_IO);
        }
        if (fds[1].revents != 0 && serve_bus(p, now_s) != 0) {
            return fail(p, XSL_BUS_GONE);
        }
        if (fds[0].revents != 0) {
            if (p->rx_len == sizeof p->rx) {
                return fail(p, XSL_OVERFLOW);
            }
            ssize_t got = recv(p->link_fd, p->rx + p->rx_len, sizeof p->rx - p->rx_len, 0);
            if (got < 0) {
                if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
                    continue;
                }
                return fail(p, XSL_LINK_GONE);
            }
            if (got == 0) {
                return fail(p, XSL_LINK_GONE);
            }
            p->rx_len += (size_t)got;
        }
    }
    drain_bus(p, now_s);
    /* The whole frames out (without the TIME_STEP ACKs, if asked); the rest stays. */
    size_t n = 0u;
    for (size_t start = 0u; start < frames_end;) {
        const uint8_t *zero = memchr(p->rx + start, 0, frames_end - start);
        const size_t end = (size_t)(zero - p->rx) + 1u;
        uint8_t err = 0u;
        if (take_step_acks && step_ack(p->rx + start, end - 1u - start, ps, &err)) {
            if (err != 0u) {
                p->refused_err = err;
                return fail(p, XSL_REFUSED);
            }
        } else {
            if (cap - n < end - start) {
                return fail(p, XSL_OVERFLOW);
            }
            memcpy(out + n, p->rx + start, end - start);
            n += end - start;
        }
        start = end;
    }
    memmove(p->rx, p->rx + frames_end, p->rx_len - frames_end);
    p->rx_len -= frames_end;
    return n;
}

size_t xsl_exchange(xsl_process_t *p, const uint8_t *in, size_t len, uint8_t *out, size_t cap, int strict)
{
    if (p == NULL || (in == NULL && len > 0u) || (out == NULL && cap > 0u)) {
        return 0u;
    }
    return exchange(p, in, len, out, cap, strict, 0);
}

size_t xsl_step_exchange(void *p, const uint8_t *in, size_t len, uint8_t *out, size_t cap)
{
    if (p == NULL || (in == NULL && len > 0u) || (out == NULL && cap > 0u)) {
        return 0u;
    }
    return exchange((xsl_process_t *)p, in, len, out, cap, 1, 1);
}

uint32_t xsl_time_us(const void *p) { return p != NULL ? ((const xsl_process_t *)p)->time_us : 0u; }

uint32_t xsl_next_due_us(const void *p) { return xsl_time_us(p); }
