// A firmware instance on the in-memory port, driven through the link like a
// host would: requests in, frames out (header-only, for tests/c/test_ctrl*).
#pragma once

#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "ctrl_test_port.hpp"

extern "C" {
#include "ctrl.h"
#include "dxl.h"
#include "kin.h"
#include "link.h"
}

/** A frame the firmware sent on the link. */
struct ctrl_test_frame_t {
    uint8_t type;
    uint16_t seq;
    uint8_t flags;
    std::vector<uint8_t> payload;
};

/** Encode @p msg as a frame and queue it for the firmware. */
inline void ctrl_test_send(const link_msg_t &msg, uint16_t seq, uint8_t flags = 0)
{
    std::vector<uint8_t> buf(LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN));
    link_result_t r = link_msg_encode_frame(&msg, seq, flags, buf.data(), buf.size());
    ASSERT_EQ(r.err, CIQR_OK);
    buf.resize(r.len);
    ctrl_test_link_push(buf);
}

/** Queue a request without payload of @p type. */
inline void ctrl_test_send_empty(uint8_t type, uint16_t seq, uint8_t flags = 0)
{
    link_msg_t m{};
    m.type = type;
    ctrl_test_send(m, seq, flags);
}

/** The host side's frame decoder (one per test binary, reset at every boot). */
inline link_decoder_t &ctrl_test_decoder(bool reset = false)
{
    static uint8_t buf[LINK_FRAME_MAX_RAW_LEN];
    static link_decoder_t dec;
    static bool ready = false;
    if (!ready || reset) {
        (void)link_decoder_init(&dec, buf, sizeof buf);
        ready = true;
    }
    return dec;
}

/** Decode every frame the firmware sent since the last call. */
inline std::vector<ctrl_test_frame_t> ctrl_test_frames()
{
    std::vector<ctrl_test_frame_t> out;
    std::vector<uint8_t> bytes = ctrl_test_link_take();
    size_t off = 0;
    while (off < bytes.size()) {
        link_frame_t f;
        link_feed_result_t r = link_decoder_feed(&ctrl_test_decoder(), bytes.data() + off, bytes.size() - off, &f);
        if (r.consumed == 0) {
            break;
        }
        off += r.consumed;
        if (r.rx == LINK_RX_FRAME) {
            out.push_back({f.type, f.seq, f.flags, std::vector<uint8_t>(f.payload, f.payload + f.payload_len)});
        }
    }
    return out;
}

struct ctrl_test_rig {
    std::unique_ptr<ctrl_t> c = std::make_unique<ctrl_t>();
    std::vector<ctrl_test_frame_t> frames; ///< everything received since boot (or clear())
    uint16_t seq = 100;

    /** Boot on a fresh port (or a rebooted one keeping its flash). */
    void boot(bool lockstep = true, bool keep_flash = false)
    {
        ctrl_test_reset(lockstep, keep_flash);
        reinit();
    }

    /**
     * The control rate the rig runs the firmware at, Hz: 50, the rate the
     * tick counts of these tests are written in (ticks() of 20 ms), set
     * after every boot without a link message. 0 keeps the firmware's own
     * (the default, 200 Hz, or a stored value): the tests of the default rate.
     */
    uint16_t rate_hz = 50;

    /** ctrl_init() again on the same port state (a firmware restart). */
    void reinit()
    {
        (void)ctrl_test_decoder(/*reset=*/true);
        ASSERT_EQ(ctrl_init(c.get()), CIQR_OK);
        if (rate_hz != 0) {
            uint32_t old_period = period_us();
            ASSERT_EQ(params_set_u32(&c->params, CTRL_P_CTRL_RATE, rate_hz), CIQR_OK);
            c->tick_due_us = c->tick_due_us - old_period + period_us(); /* the first tick one new period after boot */
        }
        collect();
    }

    /** One control period at the firmware's ctrl.rate_hz, us (ctrl_period_us). */
    uint32_t period_us() const
    {
        uint32_t hz = c->pval[CTRL_P_CTRL_RATE].u;
        return (1000000u + hz / 2u) / hz;
    }

    void collect()
    {
        for (auto &f : ctrl_test_frames()) {
            frames.push_back(f);
        }
    }

    void poll()
    {
        ctrl_poll(c.get());
        collect();
    }

    void clear()
    {
        collect();
        frames.clear();
        (void)ctrl_test_bus_take();
    }

    /** Frames of @p type received so far. */
    std::vector<ctrl_test_frame_t> of(uint8_t type) const
    {
        std::vector<ctrl_test_frame_t> out;
        for (auto &f : frames) {
            if (f.type == type) {
                out.push_back(f);
            }
        }
        return out;
    }

    /** Send @p msg, poll once, return the answer frame (ACK or typed) with the request's seq. */
    ctrl_test_frame_t request(const link_msg_t &msg, uint8_t flags = 0)
    {
        uint16_t s = ++seq;
        size_t before = frames.size();
        ctrl_test_send(msg, s, flags);
        poll();
        for (size_t i = before; i < frames.size(); i++) {
            if (frames[i].seq == s && (frames[i].type & 0xC0u) == 0x80u) {
                return frames[i];
            }
        }
        ADD_FAILURE() << "no answer to type 0x" << std::hex << (int)msg.type;
        return {};
    }

    /** Send a frame of @p type carrying @p payload as it is (also what the encoders refuse). */
    ctrl_test_frame_t request_raw(uint8_t type, const std::vector<uint8_t> &payload, uint8_t flags = 0)
    {
        uint16_t s = ++seq;
        size_t before = frames.size();
        std::vector<uint8_t> buf(LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN));
        link_result_t r = link_frame_encode(type, s, flags, payload.data(), payload.size(), buf.data(), buf.size());
        EXPECT_EQ(r.err, CIQR_OK);
        buf.resize(r.len);
        ctrl_test_link_push(buf);
        poll();
        for (size_t i = before; i < frames.size(); i++) {
            if (frames[i].seq == s && (frames[i].type & 0xC0u) == 0x80u) {
                return frames[i];
            }
        }
        ADD_FAILURE() << "no answer to type 0x" << std::hex << (int)type;
        return {};
    }

    ctrl_test_frame_t request_empty(uint8_t type)
    {
        link_msg_t m{};
        m.type = type;
        return request(m);
    }

    static link_ack_t ack_of(const ctrl_test_frame_t &f)
    {
        link_ack_t a{};
        EXPECT_EQ(f.type, LINK_MSG_ACK);
        EXPECT_EQ(link_ack_decode(f.payload.data(), f.payload.size(), &a), CIQR_OK);
        return a;
    }

    link_ack_t ack(const link_msg_t &msg, uint8_t flags = 0) { return ack_of(request(msg, flags)); }
    link_ack_t ack_empty(uint8_t type) { return ack_of(request_empty(type)); }

    link_info_t info()
    {
        ctrl_test_frame_t f = request_empty(LINK_MSG_INFO_REQ);
        link_info_t i{};
        EXPECT_EQ(f.type, LINK_MSG_INFO);
        EXPECT_EQ(link_info_decode(f.payload.data(), f.payload.size(), &i), CIQR_OK);
        return i;
    }

    link_ack_t set_param(const char *name, uint8_t type, link_word_t w)
    {
        link_msg_t m{};
        m.type = LINK_MSG_PARAM_SET;
        m.as.param_set.index = LINK_PARAM_BY_NAME;
        std::strncpy(m.as.param_set.name, name, LINK_PARAM_NAME_MAX_LEN);
        m.as.param_set.value.type = type;
        m.as.param_set.value.as = w;
        return ack(m);
    }
    link_ack_t set_f32(const char *name, float v)
    {
        link_word_t w{};
        w.f32 = v;
        return set_param(name, LINK_VALUE_F32, w);
    }
    link_ack_t set_u8(const char *name, uint8_t v)
    {
        link_word_t w{};
        w.u8 = v;
        return set_param(name, LINK_VALUE_U8, w);
    }
    link_ack_t set_u16(const char *name, uint16_t v)
    {
        link_word_t w{};
        w.u16 = v;
        return set_param(name, LINK_VALUE_U16, w);
    }
    link_ack_t set_u32(const char *name, uint32_t v)
    {
        link_word_t w{};
        w.u32 = v;
        return set_param(name, LINK_VALUE_U32, w);
    }
    link_ack_t set_bool(const char *name, bool v)
    {
        link_word_t w{};
        w.b = v;
        return set_param(name, LINK_VALUE_BOOL, w);
    }

    link_param_value_t get_param(const char *name)
    {
        link_msg_t m{};
        m.type = LINK_MSG_PARAM_GET;
        m.as.param_get.index = LINK_PARAM_BY_NAME;
        std::strncpy(m.as.param_get.name, name, LINK_PARAM_NAME_MAX_LEN);
        ctrl_test_frame_t f = request(m);
        link_param_value_t v{};
        EXPECT_EQ(f.type, LINK_MSG_PARAM_VALUE);
        EXPECT_EQ(link_param_value_decode(f.payload.data(), f.payload.size(), &v), CIQR_OK);
        return v;
    }

    link_ack_t mode(uint8_t mode)
    {
        link_msg_t m{};
        m.type = LINK_MSG_MODE_SET;
        m.as.mode_set.mode = mode;
        return ack(m);
    }

    link_ack_t damage(uint8_t legs, uint16_t joints)
    {
        link_msg_t m{};
        m.type = LINK_MSG_DAMAGE_SET;
        m.as.damage_set.legs = legs;
        m.as.damage_set.joints = joints;
        return ack(m);
    }

    /** TIME_STEP with ACK_REQ (any advance, also above the bound); returns the ACK. */
    link_ack_t step(uint32_t us)
    {
        std::vector<uint8_t> p = {(uint8_t)us, (uint8_t)(us >> 8), (uint8_t)(us >> 16), (uint8_t)(us >> 24)};
        return ack_of(request_raw(LINK_MSG_TIME_STEP, p, LINK_FLAG_ACK_REQ));
    }

    /**
     * Level, still IMU samples at 100 Hz for @p seconds (lockstep): the AHRS
     * levels and estimates its gyro bias, so MUD and SLMIC start at once
     * instead of standing until the heading is ready (ctrl.h).
     */
    void settle_heading(float seconds = 3.0f)
    {
        link_msg_t m{};
        m.type = LINK_MSG_SENSOR_INJECT;
        m.as.sensor_inject.accel_g[2] = 1.0f;
        for (unsigned k = 0; k < static_cast<unsigned>(seconds * 100.0f); k++) {
            imu_t_us += 10000u;
            m.as.sensor_inject.time_us = imu_t_us;
            ctrl_test_send(m, seq++);
            poll();
            step(10000);
        }
        EXPECT_TRUE(info().board_flags & CTRL_FLAG_HEADING_READY);
    }

    uint32_t imu_t_us = 0; ///< time of the last settle_heading() sample

    /** Lockstep ticks of one control period each (20 ms at the rig's 50 Hz). */
    void ticks(unsigned n)
    {
        for (unsigned i = 0; i < n; i++) {
            link_ack_t a = step(period_us());
            EXPECT_EQ(a.err, CIQR_OK);
        }
    }

    std::vector<link_event_t> events(uint8_t code) const
    {
        std::vector<link_event_t> out;
        for (auto &f : of(LINK_MSG_EVENT)) {
            link_event_t e{};
            if (link_event_decode(f.payload.data(), f.payload.size(), &e) == CIQR_OK && e.code == code) {
                out.push_back(e);
            }
        }
        return out;
    }

    bool last_telemetry(link_telemetry_t *t) const
    {
        auto tf = of(LINK_MSG_TELEMETRY);
        if (tf.empty()) {
            return false;
        }
        return link_telemetry_decode(tf.back().payload.data(), tf.back().payload.size(), t) == CIQR_OK;
    }
};

/** The bus packets of one instruction (and, for sync instructions, one address). */
inline std::vector<ctrl_test_packet_t> ctrl_test_filter(const std::vector<ctrl_test_packet_t> &log, uint8_t inst,
                                                         int address = -1)
{
    std::vector<ctrl_test_packet_t> out;
    for (auto &p : log) {
        if (p.inst == inst &&
            (address < 0 || (p.params.size() >= 2 && (p.params[0] | (p.params[1] << 8)) == address))) {
            out.push_back(p);
        }
    }
    return out;
}

/** IDs listed in a sync read/write packet with @p data_len bytes per servo (0 for a sync read). */
inline std::vector<uint8_t> ctrl_test_sync_ids(const ctrl_test_packet_t &p, unsigned data_len)
{
    std::vector<uint8_t> ids;
    for (size_t i = 4; i < p.params.size(); i += 1u + data_len) {
        ids.push_back(p.params[i]);
    }
    return ids;
}

/** Goal ticks of a Goal Position sync write: id -> ticks. */
inline std::vector<std::pair<uint8_t, int>> ctrl_test_goals(const ctrl_test_packet_t &p)
{
    std::vector<std::pair<uint8_t, int>> out;
    for (size_t i = 4; i + 2 < p.params.size(); i += 3) {
        out.push_back({p.params[i], p.params[i + 1] | (p.params[i + 2] << 8)});
    }
    return out;
}
