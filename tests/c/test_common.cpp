#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "vectors.hpp"

extern "C" {
#include "ciqr_crc.h"
#include "ciqr_fcmp.h"
}

#include <cmath>
#include <cstring>
#include <limits>

namespace {

std::vector<uint8_t> input_of(const nlohmann::json &v)
{
    if (v.contains("ascii")) {
        const std::string s = v["ascii"];
        return std::vector<uint8_t>(s.begin(), s.end());
    }
    return ciqr_test::hex_bytes(v["hex"]);
}

TEST(Crc, Crc16CcittMatchesVectors)
{
    const auto vectors = ciqr_test::load_vectors("crc.json");
    for (const auto &v : vectors["crc16_ccitt_false"]) {
        const auto data = input_of(v);
        const uint16_t expected = static_cast<uint16_t>(std::stoul(v["crc"].get<std::string>(), nullptr, 16));
        EXPECT_EQ(ciqr_crc16_ccitt(CIQR_CRC16_INIT, data.data(), data.size()), expected) << v.dump();
    }
}

TEST(Crc, Crc32MatchesVectors)
{
    const auto vectors = ciqr_test::load_vectors("crc.json");
    for (const auto &v : vectors["crc32"]) {
        const auto data = input_of(v);
        const uint32_t expected = static_cast<uint32_t>(std::stoul(v["crc"].get<std::string>(), nullptr, 16));
        EXPECT_EQ(ciqr_crc32_update(CIQR_CRC32_INIT, data.data(), data.size()), expected) << v.dump();
    }
}

/* The bitwise definition (poly 0x1021, MSB first): the oracle of the table. */
uint16_t crc16_bitwise(uint16_t crc, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        crc = static_cast<uint16_t>(crc ^ (data[i] << 8));
        for (int bit = 0; bit < 8; bit++) {
            crc = static_cast<uint16_t>((crc & 0x8000u) ? (crc << 1) ^ 0x1021u : crc << 1);
        }
    }
    return crc;
}

TEST(Crc, Crc16TableAgreesWithTheBitwiseDefinitionForEveryByteAndStart)
{
    // Every table entry is reached by some (start, byte) pair; a wrong entry
    // or a wrong index fails here.
    for (unsigned start : {0x0000u, 0xFFFFu, 0x1D0Fu, 0x8000u, 0x00FFu}) {
        for (unsigned b = 0; b < 256u; b++) {
            const uint8_t byte = static_cast<uint8_t>(b);
            ASSERT_EQ(ciqr_crc16_ccitt(static_cast<uint16_t>(start), &byte, 1),
                      crc16_bitwise(static_cast<uint16_t>(start), &byte, 1))
                << "start " << start << " byte " << b;
        }
    }
    std::vector<uint8_t> data(1000);
    uint32_t x = 12345u;
    for (auto &d : data) {
        x = x * 1103515245u + 12345u;
        d = static_cast<uint8_t>(x >> 16);
    }
    EXPECT_EQ(ciqr_crc16_ccitt(CIQR_CRC16_INIT, data.data(), data.size()),
              crc16_bitwise(CIQR_CRC16_INIT, data.data(), data.size()));
}

TEST(Crc, IncrementalEqualsOneShot)
{
    const uint8_t data[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    const uint16_t c16 = ciqr_crc16_ccitt(ciqr_crc16_ccitt(CIQR_CRC16_INIT, data, 4), data + 4, 6);
    EXPECT_EQ(c16, ciqr_crc16_ccitt(CIQR_CRC16_INIT, data, sizeof data));
    const uint32_t c32 = ciqr_crc32_update(ciqr_crc32_update(CIQR_CRC32_INIT, data, 3), data + 3, 7);
    EXPECT_EQ(c32, ciqr_crc32_update(CIQR_CRC32_INIT, data, sizeof data));
}

}  // namespace

// ciqr_f32_order stands in for float compares (dxl_degs_to_ticks, link_cdeg_from_deg):
// for every pair of non-NaN floats among the edges (zeros of both signs,
// denormals, the largest finite, infinities, the clamps' constants) and seeded
// random bit patterns, each of <, <=, ==, >=, > says what the float compare
// says; ciqr_f32_is_nan is std::isnan on all of them and on NaNs of both signs.
TEST(FloatOrder, IntegerKeysCompareAsTheFloatsDo)
{
    auto from_bits = [](uint32_t u) {
        float f;
        std::memcpy(&f, &u, sizeof f);
        return f;
    };
    const float inf = std::numeric_limits<float>::infinity();
    std::vector<float> v{0.0f, -0.0f, 1e-45f, -1e-45f, 1.17549435e-38f, -1.17549435e-38f,
                         std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(), inf, -inf,
                         0.5f, -0.5f, 1.0f, 32766.5f, -32766.5f, 32766.49f, 1023.0f, 1022.9999f, 0.49999997f};
    uint32_t seed = 99u;
    for (int i = 0; i < 400; i++) {
        seed = seed * 1664525u + 1013904223u;
        const float f = from_bits(seed);
        if (!std::isnan(f)) {
            v.push_back(f);
        }
    }
    for (float a : v) {
        ASSERT_FALSE(ciqr_f32_is_nan(a)) << a;
        for (float b : v) {
            const int32_t ka = ciqr_f32_order(a), kb = ciqr_f32_order(b);
            ASSERT_EQ(ka < kb, a < b) << a << " " << b;
            ASSERT_EQ(ka <= kb, a <= b) << a << " " << b;
            ASSERT_EQ(ka == kb, a == b) << a << " " << b;
            ASSERT_EQ(ka >= kb, a >= b) << a << " " << b;
            ASSERT_EQ(ka > kb, a > b) << a << " " << b;
            ASSERT_EQ(ciqr_f32_lt(a, b), a < b) << a << " " << b; // this build's variant
            ASSERT_EQ(ciqr_f32_le(a, b), a <= b) << a << " " << b;
            ASSERT_EQ(ciqr_f32_gt(a, b), a > b) << a << " " << b;
            ASSERT_EQ(ciqr_f32_ge(a, b), a >= b) << a << " " << b;
        }
    }
    for (uint32_t nan : {0x7FC00000u, 0xFFC00000u, 0x7F800001u, 0xFF800001u, 0x7FFFFFFFu, 0xFFFFFFFFu}) {
        EXPECT_TRUE(ciqr_f32_is_nan(from_bits(nan))) << std::hex << nan;
    }
}
