/*
 * sil_link: the simulator's end of the out-of-process firmware's two
 * sockets (sim/sil.py: FirmwareProcess.exchange and BusServer) in C, so a
 * lockstep step of `ciqr_fw_posix --lockstep` costs the round trip and no
 * Python: the frames go out in one write, and until every frame that wants
 * an answer has one (a request, a stream frame with ACK_REQ) one poll()
 * loop serves both sockets, the bus's requests answered by the native
 * servo bus (xl320_bank) with all their status packets at once.
 *
 * What comes back is every whole frame the firmware sent (up to its last
 * 0x00), as FirmwareProcess.exchange returns it. For the fil loop in C
 * (fil_loop.c, through xsl_step_exchange) the ACK of each TIME_STEP is
 * taken here instead of by the link client, as FirmwareInTheLoop's
 * _deliver_acked takes it, and a refused TIME_STEP is an error.
 * tests/python/test_sil.py holds this and the Python end together.
 */
#ifndef SIL_LINK_H
#define SIL_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "xl320_bank.h"

#define XSL_RX_BYTES (256u * 1024u)

/* xsl_error values (after a call; 0: none). */
#define XSL_OK 0
#define XSL_TIMEOUT 1      /* an answer did not come within timeout_s (strict) */
#define XSL_LINK_GONE 2    /* the firmware closed its link */
#define XSL_BUS_GONE 3     /* the firmware closed its servo bus */
#define XSL_REFUSED 4      /* a TIME_STEP's ACK refused it (refused_err) */
#define XSL_OVERFLOW 5     /* more whole frames than the output holds, or a frame beyond XSL_RX_BYTES */
#define XSL_IO 6           /* a socket call failed */

/** Answers owed by the exchange under way: seq, and a TIME_STEP's advance (private). */
#define XSL_MAX_OWED 1024u
typedef struct {
    size_t n;
    uint16_t seq[XSL_MAX_OWED];
    uint32_t advance[XSL_MAX_OWED];
} xsl_owed_t;

/** The end of one firmware process (caller-owned; the binding fills the in members). */
typedef struct {
    /* in */
    int link_fd, bus_fd;        /* connected, non-blocking */
    xlb_bank_t *bank;           /* the world's native servo bus */
    const double *now_s;        /* physics time, the bus's timeline (NULL: 0) */
    double timeout_s;           /* longest wait for an owed answer */
    /* out */
    uint32_t time_us;           /* firmware time: what its TIME_STEP ACKs moved it by */
    int error, refused_err;
    uint64_t bus_writes, bus_reads, bus_bytes_written, bus_bytes_read;
    /* private */
    xsl_owed_t owed, steps;
    size_t rx_len;
    uint8_t rx[XSL_RX_BYTES];
    uint8_t reply[XLB_REPLY_CAPACITY];
    uint8_t bus_in[65536];
} xsl_process_t;

size_t xsl_process_size(void);

/**
 * FirmwareProcess.exchange(): send @p in (whole frames), serve the bus
 * until every frame in it that wants an answer has one (@p strict: else
 * XSL_TIMEOUT; not strict: give up after timeout_s), drain the bus, and
 * copy every whole frame received to @p out. Returns the bytes copied; on a
 * failure 0 and error set.
 */
size_t xsl_exchange(xsl_process_t *p, const uint8_t *in, size_t len, uint8_t *out, size_t cap, int strict);

/** xsl_exchange() (strict) for fil_loop.c, with each TIME_STEP's ACK taken out of the output (a
 * refusal: error XSL_REFUSED); signature of xfl_firmware_api_t's exchange. */
size_t xsl_step_exchange(void *p, const uint8_t *in, size_t len, uint8_t *out, size_t cap);
/** Firmware time (xfl_firmware_api_t's time_us). */
uint32_t xsl_time_us(const void *p);
/** The process cannot tell when it is next due: at once, every step (xfl_firmware_api_t's next_due_us). */
uint32_t xsl_next_due_us(const void *p);

#endif /* SIL_LINK_H */
