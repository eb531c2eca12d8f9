/*
 * The whole firmware (ctrl on the in-memory port of tests/c/support) fed
 * link bytes, the way a host, a broken cable or an attacker would. The input
 * is a list of records, kind = first byte % 4:
 *   0  raw link bytes [len][bytes...] (noise, partial or corrupt frames)
 *   1  a frame with the right CRC: [type][flags][seq u16][len][payload...],
 *      so the message handlers behind the CRC are reached
 *   2  a servo fault: [id][what] (silent, jammed, hardware error, healthy)
 *   3  run the firmware: [polls] more ctrl_poll() calls
 * Byte 0 bit 0 picks lockstep (a simulator owns time) or a free clock. After
 * the records the firmware must still answer INFO_REQ with INFO: whatever it
 * was sent, it keeps running. The work of the input is bounded: the firmware
 * clock may not advance by more than LINK_TIME_STEP_MAX_US per frame the
 * bytes could hold (the TIME_STEP of regressions/ctrl/time_step_0x7fffffff ran
 * ~10^5 ticks in one call before the bound), checked exactly, not by a timer.
 * An input also stops taking records once the firmware clock has run
 * kInputBudgetUs: without that, inputs grown to dozens of 1 s TIME_STEPs ran
 * ~10^4 ticks each and a long run managed ~230 executions a second. The one
 * record that crosses the budget still runs whole, so a message that does
 * unbounded work is still caught by the check above.
 */
#include <cstring>
#include <vector>

#include "ctrl_test_port.hpp"
#include "fuzz.h"

extern "C" {
#include "ctrl.h"
#include "link.h"
}

namespace {

ctrl_t g_ctrl;
uint8_t g_dec_buf[LINK_FRAME_MAX_RAW_LEN];
size_t g_pushed; /* link bytes fed to the firmware by this input */
/* Fewest wire bytes of a frame: 7 raw, a COBS code byte, the delimiter. */
constexpr size_t kMinFrameWire = 9u;
/* Firmware time an input may spend before its remaining records are skipped:
 * 50 ticks at the 200 Hz default, longer than any fault takes to detect. */
constexpr uint32_t kInputBudgetUs = LINK_TIME_STEP_MAX_US / 4u;

void push(const std::vector<uint8_t> &bytes)
{
    g_pushed += bytes.size();
    ctrl_test_link_push(bytes);
}

void poll(unsigned times)
{
    for (unsigned i = 0; i < times; i++) {
        ctrl_poll(&g_ctrl);
    }
    (void)ctrl_test_link_take();
    (void)ctrl_test_bus_take();
}

void push_frame(uint8_t type, uint8_t flags, uint16_t seq, const uint8_t *payload, size_t len)
{
    std::vector<uint8_t> wire(LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN) + 1u);
    wire[0] = 0u; /* ends whatever raw bytes came before */
    link_result_t r = link_frame_encode(type, seq, flags, payload, len, wire.data() + 1, wire.size() - 1u);
    FUZZ_CHECK(r.err == CIQR_OK);
    wire.resize(r.len + 1u);
    push(wire);
}

void servo_fault(uint8_t id, uint8_t what)
{
    ctrl_test_servo_t &s = ctrl_test_servo(1u + id % 12u);
    s.no_reply = (what & 3u) == 1u;
    s.stuck = (what & 3u) == 2u;
    s.hw_error = (what & 3u) == 3u ? (uint8_t)(what >> 2) : 0u;
}

bool answers_info()
{
    const uint16_t seq = 0xBEEF;
    push_frame(LINK_MSG_INFO_REQ, 0u, seq, nullptr, 0u);
    link_decoder_t dec;
    FUZZ_CHECK(link_decoder_init(&dec, g_dec_buf, sizeof g_dec_buf) == CIQR_OK);
    for (unsigned round = 0; round < 8u; round++) {
        ctrl_poll(&g_ctrl);
        std::vector<uint8_t> out = ctrl_test_link_take();
        size_t off = 0;
        while (off < out.size()) {
            link_frame_t f;
            link_feed_result_t r = link_decoder_feed(&dec, out.data() + off, out.size() - off, &f);
            off += r.consumed;
            if (r.rx == LINK_RX_FRAME && f.type == LINK_MSG_INFO && f.seq == seq) {
                link_info_t info;
                return link_info_decode(f.payload, f.payload_len, &info) == CIQR_OK;
            }
        }
    }
    return false;
}

/*
 * The firmware just booted: clock mode @p clock (0 lockstep, 1 free). The
 * first input of each mode boots it for real (port reset, ctrl_init, one
 * poll) and keeps the port and ctrl_t as they are then; every later input
 * restores both. Booting is three quarters of an input's work (the parameter
 * table's checks, the servo probe), and the restored state is that boot's,
 * byte for byte (ctrl_t points only into itself and the port).
 */
void boot_from_snapshot(unsigned clock)
{
    static ctrl_t booted[2];
    static bool have[2];
    if (!have[clock]) {
        ctrl_test_reset(clock == 0u, false);
        FUZZ_CHECK(ctrl_init(&g_ctrl) == CIQR_OK);
        poll(1u);
        booted[clock] = g_ctrl;
        ctrl_test_port_save(clock);
        have[clock] = true;
        return;
    }
    g_ctrl = booted[clock];
    ctrl_test_port_restore(clock);
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_in_t in = {data, size, 0u};
    boot_from_snapshot(fuzz_u8(&in) & 1u);
    g_pushed = 0u;
    const uint32_t t0_us = hal_time_us();
    for (unsigned rec = 0; rec < 64u && fuzz_left(&in) > 0u && (uint32_t)(hal_time_us() - t0_us) < kInputBudgetUs;
         rec++) {
        uint8_t kind = fuzz_u8(&in) % 4u;
        size_t n = 0;
        if (kind == 0u) {
            const uint8_t *bytes = fuzz_take(&in, fuzz_u8(&in), &n);
            push(std::vector<uint8_t>(bytes, bytes + n));
            poll(1u);
        } else if (kind == 1u) {
            uint8_t type = fuzz_u8(&in), flags = fuzz_u8(&in);
            uint16_t seq = fuzz_u16(&in);
            const uint8_t *payload = fuzz_take(&in, fuzz_u8(&in), &n);
            push_frame(type, flags, seq, payload, n);
            poll(1u);
        } else if (kind == 2u) {
            uint8_t id = fuzz_u8(&in);
            servo_fault(id, fuzz_u8(&in));
        } else {
            poll(1u + fuzz_u8(&in) % 8u);
        }
    }
    const uint64_t advanced_us = (uint32_t)(hal_time_us() - t0_us);
    FUZZ_CHECK(advanced_us <= (uint64_t)LINK_TIME_STEP_MAX_US * (g_pushed / kMinFrameWire + 1u));
    FUZZ_CHECK(answers_info());
    return 0;
}
