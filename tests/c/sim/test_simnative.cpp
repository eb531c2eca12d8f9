// The simulator's native library (sim/native) under the sanitizers: the bus
// twin and the stream framing must take any bytes without reading or writing
// out of bounds. Their behaviour is held against the Python reference in
// tests/python/test_native_bus.py and test_fil_core.py; the two golden
// packets here are the reference's output (sim/dxl_protocol.py, link framing).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

extern "C" {
#include "link_frames.h"
#include "xl320_bank.h"
}

namespace {

std::vector<uint8_t> hex(const char *s)
{
    std::vector<uint8_t> out;
    for (; s[0] != '\0' && s[1] != '\0'; s += 2) {
        out.push_back(static_cast<uint8_t>(std::stoi(std::string(s, 2), nullptr, 16)));
    }
    return out;
}

// xorshift64*: a fixed, portable byte stream for the fuzz rounds.
struct Rng {
    uint64_t s = 0x9E3779B97F4A7C15ull;
    uint64_t next()
    {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        return s * 2685821657736338717ull;
    }
    uint32_t below(uint32_t n) { return static_cast<uint32_t>(next() % n); }
};

// Dynamixel CRC-16 (poly 0x8005), to make some fuzz packets well-formed.
uint16_t dxl_crc(const uint8_t *p, size_t n)
{
    uint16_t crc = 0;
    for (size_t i = 0; i < n; i++) {
        crc ^= static_cast<uint16_t>(p[i] << 8);
        for (int b = 0; b < 8; b++) {
            crc = static_cast<uint16_t>((crc & 0x8000u) ? (crc << 1) ^ 0x8005u : crc << 1);
        }
    }
    return crc;
}

xlb_model_t xl320()
{
    xlb_model_t m{};
    m.stall_torque_nm = 0.39;
    m.no_load_speed_rad_s = 114.0 * (2.0 * M_PI / 60.0);
    m.deg_per_tick = 300.0 / 1024.0;
    m.min_torque_fraction = 0.1;
    m.center_tick = 512;
    m.voltage_code = 74;
    m.temperature_code = 32;
    m.firmware_version = 29;
    return m;
}

struct Bus {
    std::vector<uint64_t> bank_mem, port_mem;
    xlb_bank_t *bank;
    xlb_port_t *port;
    explicit Bus(unsigned servos)
        : bank_mem(xlb_bank_size() / 8 + 1), port_mem(xlb_port_size() / 8 + 1),
          bank(reinterpret_cast<xlb_bank_t *>(bank_mem.data())), port(reinterpret_cast<xlb_port_t *>(port_mem.data()))
    {
        EXPECT_EQ(xlb_bank_init(bank, 1000000u), XLB_OK);
        xlb_model_t m = xl320();
        for (unsigned id = 1; id <= servos; id++) {
            EXPECT_GE(xlb_add_first_order(bank, id, &m, 0.0, 0.02, 2.0), 0);
        }
        EXPECT_EQ(xlb_port_init(port, bank), XLB_OK);
    }
};

TEST(SimNativeBus, a_ping_gets_the_reference_status_packet)
{
    Bus bus(1);
    std::vector<uint8_t> ping = hex("fffffd0001030001194e");
    xlb_write(bus.bank, ping.data(), ping.size(), 0.0);
    uint8_t rx[64];
    size_t n = xlb_read(bus.bank, true, 0.0, rx, sizeof rx);
    EXPECT_EQ(std::vector<uint8_t>(rx, rx + n), hex("fffffd0001070055005e011d1f47"));
}

TEST(SimNativeBus, any_bytes_on_the_bus_stay_in_bounds)
{
    Bus bus(12);
    Rng rng;
    std::vector<uint8_t> buf(1500), rx(2048);
    double t = 0.0;
    int64_t now_us = 0;
    size_t answered = 0; // status bytes that came back: the rounds reached the servos
    for (int round = 0; round < 20000; round++) {
        size_t n = rng.below(static_cast<uint32_t>(buf.size()));
        for (size_t i = 0; i < n; i++) {
            buf[i] = static_cast<uint8_t>(rng.next());
        }
        if (n >= 10 && rng.below(2) == 0) { // a well-formed packet of random content
            uint16_t len = static_cast<uint16_t>(n - 7);
            uint8_t head[] = {0xFF, 0xFF, 0xFD, 0x00};
            std::copy(head, head + 4, buf.begin());
            buf[4] = static_cast<uint8_t>(rng.below(2) ? 0xFE : 1 + rng.below(14));
            buf[5] = static_cast<uint8_t>(len & 0xFF);
            buf[6] = static_cast<uint8_t>(len >> 8);
            static const uint8_t inst[] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x82, 0x83, 0x92, 0x93};
            buf[7] = inst[rng.below(sizeof inst)];
            uint16_t crc = dxl_crc(buf.data(), n - 2);
            buf[n - 2] = static_cast<uint8_t>(crc & 0xFF);
            buf[n - 1] = static_cast<uint8_t>(crc >> 8);
        }
        size_t cap = rng.below(static_cast<uint32_t>(rx.size()));
        switch (rng.below(3)) {
        case 0:
            xlb_write(bus.bank, buf.data(), n, t);
            // It copies at most cap and says how many it took off the bus.
            {
                size_t got = xlb_read(bus.bank, rng.below(2) == 0, t + 1e-3 * rng.below(20), rx.data(), cap);
                EXPECT_LE(got, XLB_REPLY_CAPACITY);
                answered += got;
            }
            break;
        case 1:
            xlb_port_bus_fn(bus.port, static_cast<uint32_t>(now_us), buf.data(), n, nullptr, 0u, 3000u);
            EXPECT_LE(xlb_port_bus_fn(bus.port, static_cast<uint32_t>(now_us), nullptr, 0u, rx.data(), cap,
                                      rng.below(5000)),
                      cap);
            break;
        default:
            xlb_update(bus.bank, 1.0 / 240.0);
            break;
        }
        t += 1e-3;
        now_us += 1000;
    }
    EXPECT_GT(answered, 10000u);
}

TEST(SimNativeFrames, a_time_step_record_frames_as_the_reference_encodes_it)
{
    // encode_frame(TIME_STEP, u32 4167, seq 0x1234, flags ACK_REQ)
    std::vector<uint8_t> rec = {9, 0x01, 0x22, 0x01, 0x34, 0x12, 0x47, 0x10, 0x00, 0x00};
    uint8_t out[64];
    size_t n = xlf_encode_records(rec.data(), rec.size(), out, sizeof out);
    EXPECT_EQ(std::vector<uint8_t>(out, out + n), hex("08012201341247100103d8aa00"));
}

TEST(SimNativeFrames, any_records_stay_in_bounds_and_a_malformed_batch_writes_nothing_usable)
{
    Rng rng;
    std::vector<uint8_t> rec(4096), out(4096);
    for (int round = 0; round < 5000; round++) {
        size_t len = 0, frames = 0;
        while (true) {
            size_t n = 5 + rng.below(251);
            if (len + 1 + n > rec.size()) {
                break;
            }
            rec[len] = static_cast<uint8_t>(n);
            for (size_t i = 0; i < n; i++) {
                rec[len + 1 + i] = static_cast<uint8_t>(rng.below(4) == 0 ? 0 : rng.next());
            }
            len += 1 + n;
            frames++;
            if (rng.below(3) == 0) {
                break;
            }
        }
        size_t cap = rng.below(static_cast<uint32_t>(out.size()));
        size_t n = xlf_encode_records(rec.data(), len, out.data(), cap);
        ASSERT_LE(n, cap);
        if (n > 0) { // one 0x00 per frame, at the end of each
            size_t zeros = 0;
            for (size_t i = 0; i < n; i++) {
                zeros += out[i] == 0;
            }
            EXPECT_EQ(zeros, frames);
            EXPECT_EQ(out[n - 1], 0);
        }
        // Cut the batch anywhere inside a record: refused.
        size_t cut = 1 + rng.below(static_cast<uint32_t>(len));
        if (cut < len) {
            size_t i = 0;
            while (i + 1 + rec[i] <= cut) {
                i += 1 + rec[i];
            }
            if (i != cut) {
                EXPECT_EQ(xlf_encode_records(rec.data(), cut, out.data(), out.size()), 0u);
            }
        }
    }
    uint8_t short_len[] = {4, 1, 2, 3, 4};
    EXPECT_EQ(xlf_encode_records(short_len, sizeof short_len, out.data(), out.size()), 0u);
    EXPECT_EQ(xlf_encode_records(nullptr, 3, out.data(), out.size()), 0u);
}

} // namespace
