// Servo model tables against the e-manual transcription in
// tests/vectors/dxl_models.json, and the conversions built on them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <string>

#include "vectors.hpp"

extern "C" {
#include "dxl.h"
}

namespace {

const std::map<std::string, dxl_item_id_t> kItems = {
    {"model_number", DXL_ITEM_MODEL_NUMBER},
    {"firmware_version", DXL_ITEM_FIRMWARE_VERSION},
    {"id", DXL_ITEM_ID},
    {"baud_rate", DXL_ITEM_BAUD_RATE},
    {"return_delay_time", DXL_ITEM_RETURN_DELAY_TIME},
    {"operating_mode", DXL_ITEM_OPERATING_MODE},
    {"temperature_limit", DXL_ITEM_TEMPERATURE_LIMIT},
    {"min_voltage_limit", DXL_ITEM_MIN_VOLTAGE_LIMIT},
    {"max_voltage_limit", DXL_ITEM_MAX_VOLTAGE_LIMIT},
    {"min_position_limit", DXL_ITEM_MIN_POSITION_LIMIT},
    {"max_position_limit", DXL_ITEM_MAX_POSITION_LIMIT},
    {"status_return_level", DXL_ITEM_STATUS_RETURN_LEVEL},
    {"shutdown", DXL_ITEM_SHUTDOWN},
    {"torque_enable", DXL_ITEM_TORQUE_ENABLE},
    {"led", DXL_ITEM_LED},
    {"goal_position", DXL_ITEM_GOAL_POSITION},
    {"goal_velocity", DXL_ITEM_GOAL_VELOCITY},
    {"present_position", DXL_ITEM_PRESENT_POSITION},
    {"present_velocity", DXL_ITEM_PRESENT_VELOCITY},
    {"present_load", DXL_ITEM_PRESENT_LOAD},
    {"present_current", DXL_ITEM_PRESENT_CURRENT},
    {"present_voltage", DXL_ITEM_PRESENT_VOLTAGE},
    {"present_temperature", DXL_ITEM_PRESENT_TEMPERATURE},
    {"registered_instruction", DXL_ITEM_REGISTERED_INSTRUCTION},
    {"moving", DXL_ITEM_MOVING},
    {"hardware_error_status", DXL_ITEM_HARDWARE_ERROR_STATUS},
};

const std::map<std::string, uint8_t> kHwFlags = {
    {"input_voltage", DXL_HW_INPUT_VOLTAGE}, {"overheating", DXL_HW_OVERHEATING},
    {"motor_encoder", DXL_HW_MOTOR_ENCODER}, {"electrical_shock", DXL_HW_ELECTRICAL_SHOCK},
    {"overload", DXL_HW_OVERLOAD},
};

const nlohmann::json &models()
{
    static const nlohmann::json v = ciqr_test::load_vectors("dxl_models.json")["models"];
    return v;
}

const dxl_model_t *model_of(const nlohmann::json &m)
{
    const dxl_model_t *model = dxl_model_find(m["model_number"].get<uint16_t>());
    EXPECT_NE(model, nullptr) << m["name"];
    return model;
}

TEST(DxlModel, EveryItemSitsAtTheEmanualAddressWithTheEmanualSize)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        ASSERT_NE(model, nullptr);
        EXPECT_EQ(std::string(model->name), m["name"].get<std::string>());
        EXPECT_EQ(m["items"].size() + m["absent"].size(), static_cast<size_t>(DXL_ITEM_COUNT)) << m["name"];
        for (const auto &[name, where] : m["items"].items()) {
            const dxl_item_t *item = dxl_model_item(model, kItems.at(name));
            ASSERT_NE(item, nullptr) << m["name"] << " " << name;
            EXPECT_EQ(item->address, where[0].get<int>()) << m["name"] << " " << name;
            EXPECT_EQ(item->size, where[1].get<int>()) << m["name"] << " " << name;
        }
        for (const auto &name : m["absent"]) {
            EXPECT_EQ(dxl_model_item(model, kItems.at(name)), nullptr) << m["name"] << " " << name;
        }
    }
}

TEST(DxlModel, LookupByModelNumberFindsOnlyKnownModels)
{
    EXPECT_EQ(dxl_model_find(350), &dxl_model_xl320);
    EXPECT_EQ(dxl_model_find(1060), &dxl_model_xl430_w250);
    EXPECT_EQ(dxl_model_find(1020), &dxl_model_xm430_w350);
    EXPECT_EQ(dxl_model_find(1030), nullptr);  // XM430-W210: not in the table
    EXPECT_EQ(dxl_model_find(0), nullptr);
    EXPECT_EQ(dxl_model_item(nullptr, DXL_ITEM_ID), nullptr);
    EXPECT_EQ(dxl_model_item(&dxl_model_xl320, DXL_ITEM_COUNT), nullptr);
}

TEST(DxlModel, PositionRangeCentreAndResolutionMatchTheEmanual)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        const auto &pos = m["position"];
        EXPECT_EQ(model->position_min_ticks, pos["min"].get<int>());
        EXPECT_EQ(model->position_max_ticks, pos["max"].get<int>());
        EXPECT_EQ(model->position_center_ticks, pos["center"].get<int>());
        EXPECT_FLOAT_EQ(model->ticks_per_deg, pos["ticks"].get<float>() / pos["degrees"].get<float>());
        for (const auto &[unit, value] : m["units"].items()) {
            const float expected = value.get<float>();
            if (unit == "velocity_rpm_per_lsb") {
                EXPECT_FLOAT_EQ(model->velocity_rpm_per_lsb, expected);
            } else if (unit == "load_percent_per_lsb") {
                EXPECT_FLOAT_EQ(model->load_percent_per_lsb, expected);
            } else if (unit == "current_ma_per_lsb") {
                EXPECT_FLOAT_EQ(model->current_ma_per_lsb, expected);
            } else if (unit == "voltage_v_per_lsb") {
                EXPECT_FLOAT_EQ(model->voltage_v_per_lsb, expected);
            }
        }
    }
}

TEST(DxlModel, DegreesToTicksRoundsToNearestAndClampsToTheRange)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        for (const auto &c : m["deg_to_ticks"]) {
            EXPECT_EQ(dxl_deg_to_ticks(model, c[0].get<float>()), c[1].get<int32_t>())
                << m["name"] << " " << c[0];
        }
        const float inf = std::numeric_limits<float>::infinity();
        EXPECT_EQ(dxl_deg_to_ticks(model, inf), model->position_max_ticks);
        EXPECT_EQ(dxl_deg_to_ticks(model, -inf), model->position_min_ticks);
        EXPECT_EQ(dxl_deg_to_ticks(model, std::nanf("")), model->position_center_ticks);
        EXPECT_EQ(dxl_deg_to_ticks(model, 1e30f), model->position_max_ticks);
    }
    EXPECT_EQ(dxl_deg_to_ticks(nullptr, 10.0f), 0);
}

// The batch form (the per-tick goals of all joints) converts each angle as
// the single call does, golden cases and edges side by side in one batch, and
// each element alone: no value leaks into its neighbour.
TEST(DxlModel, DegreesToTicksOfABatchIsEachAngleAlone)
{
    const float inf = std::numeric_limits<float>::infinity();
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        std::vector<float> deg{inf, -inf, std::nanf(""), 1e30f, -1e30f, 0.0f, -0.0f, 0.49f, -0.51f};
        for (const auto &c : m["deg_to_ticks"]) {
            deg.push_back(c[0].get<float>());
            deg.push_back(std::nanf("")); // a NaN between golden cases
        }
        for (int k = -4000; k <= 4000; k += 7) {
            deg.push_back(static_cast<float>(k) * 0.0999f);
        }
        std::vector<int32_t> ticks(deg.size() + 1, 0x5A5A5A5A);
        dxl_degs_to_ticks(model, deg.data(), ticks.data(), deg.size());
        for (size_t i = 0; i < deg.size(); i++) {
            ASSERT_EQ(ticks[i], dxl_deg_to_ticks(model, deg[i])) << m["name"] << " " << i << " " << deg[i];
        }
        EXPECT_EQ(ticks[deg.size()], 0x5A5A5A5A); // n, not one more
    }
    float one = 5.0f;
    int32_t t = 7;
    dxl_degs_to_ticks(nullptr, &one, &t, 1u);
    EXPECT_EQ(t, 0);
    dxl_degs_to_ticks(&dxl_model_xl320, nullptr, nullptr, 0u); // nothing to do, nothing touched
}

// ctrl's per-servo reading takes the XL-320's degrees a tick as a product
// (ctrl_servo.c, check_answer): bit for bit dxl_ticks_to_deg's quotient, for
// every value Present Position's two bytes can hold.
TEST(DxlModel, Xl320DegreesATickTimesTheOffsetIsTicksToDegreesForEveryReading)
{
    ASSERT_EQ(dxl_model_xl320.position_center_ticks, 512);
    for (int32_t t = 0; t <= 0xFFFF; t++) {
        const float product = static_cast<float>(t - 512) * DXL_XL320_DEG_PER_TICK;
        const float quotient = dxl_ticks_to_deg(&dxl_model_xl320, t);
        uint32_t a, b;
        std::memcpy(&a, &product, sizeof a);
        std::memcpy(&b, &quotient, sizeof b);
        ASSERT_EQ(a, b) << t;
    }
}

TEST(DxlModel, TicksToDegreesIsTheInverseAndDoesNotClamp)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        for (const auto &c : m["ticks_to_deg"]) {
            EXPECT_NEAR(dxl_ticks_to_deg(model, c[0].get<int32_t>()), c[1].get<float>(), 1e-4) << m["name"];
        }
        for (int32_t t = model->position_min_ticks; t <= model->position_max_ticks; t++) {
            ASSERT_EQ(dxl_deg_to_ticks(model, dxl_ticks_to_deg(model, t)), t) << m["name"];
        }
        // A reading past the end (multi-turn, a fault) is reported as read.
        EXPECT_GT(dxl_ticks_to_deg(model, model->position_max_ticks + 1000),
                  dxl_ticks_to_deg(model, model->position_max_ticks));
        EXPECT_TRUE(std::isfinite(dxl_ticks_to_deg(model, std::numeric_limits<int32_t>::min())));
    }
    EXPECT_EQ(dxl_clamp_ticks(&dxl_model_xl320, 5000), 1023);
    EXPECT_EQ(dxl_clamp_ticks(&dxl_model_xl430_w250, -5), 0);
    EXPECT_EQ(dxl_clamp_ticks(nullptr, -5), -5);
}

TEST(DxlModel, HardwareErrorBitsDecodePerModel)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        uint8_t known = 0;
        for (const auto &[name, bit] : m["hardware_error_bits"].items()) {
            const uint8_t raw = bit.get<uint8_t>();
            known |= raw;
            EXPECT_EQ(dxl_hw_error_decode(model, raw), kHwFlags.at(name)) << m["name"] << " " << name;
        }
        EXPECT_EQ(dxl_hw_error_decode(model, 0), 0u);
        EXPECT_EQ(dxl_hw_error_decode(model, known) & DXL_HW_UNKNOWN, 0u);
        for (int bit = 0; bit < 8; bit++) {
            const uint8_t raw = static_cast<uint8_t>(1u << bit);
            if (!(known & raw)) {
                EXPECT_EQ(dxl_hw_error_decode(model, raw), DXL_HW_UNKNOWN) << m["name"] << " bit " << bit;
            }
        }
    }
    // The same raw value means different things on different models.
    EXPECT_EQ(dxl_hw_error_decode(&dxl_model_xl320, 0x01), DXL_HW_OVERLOAD);
    EXPECT_EQ(dxl_hw_error_decode(&dxl_model_xm430_w350, 0x01), DXL_HW_INPUT_VOLTAGE);
    EXPECT_EQ(dxl_hw_error_decode(&dxl_model_xm430_w350, 0x24), DXL_HW_OVERHEATING | DXL_HW_OVERLOAD);
    EXPECT_EQ(dxl_hw_error_decode(nullptr, 0x01), DXL_HW_UNKNOWN);
}

TEST(DxlModel, BaudRateRegisterValuesFollowTheEmanualTable)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        const auto &rates = m["baud_rates"];
        for (size_t i = 0; i < rates.size(); i++) {
            uint8_t value = 0xFF;
            ASSERT_EQ(dxl_baud_to_value(model, rates[i].get<uint32_t>(), &value), CIQR_OK);
            EXPECT_EQ(value, i);
        }
        uint8_t value;
        EXPECT_EQ(dxl_baud_to_value(model, 250000, &value), CIQR_ERR_NOT_FOUND);
    }
    uint8_t value;
    EXPECT_EQ(dxl_baud_to_value(&dxl_model_xl320, 2000000, &value), CIQR_ERR_NOT_FOUND);
    EXPECT_EQ(dxl_baud_to_value(nullptr, 1000000, &value), CIQR_ERR_ARG);
}

TEST(DxlModel, SignedItemsDecodeAndEncodeAsTheEmanualDescribes)
{
    for (const auto &m : models()) {
        const dxl_model_t *model = model_of(m);
        for (const auto &c : m["signed_values"]) {
            const dxl_item_t *item = dxl_model_item(model, kItems.at(c["item"]));
            ASSERT_NE(item, nullptr);
            const auto bytes = ciqr_test::hex_bytes(c["bytes"]);
            ASSERT_EQ(bytes.size(), item->size);
            EXPECT_EQ(dxl_item_decode(item, bytes.data()), c["value"].get<int32_t>()) << m["name"] << " " << c;
            uint8_t out[4] = {};
            ASSERT_EQ(dxl_item_encode(item, c["value"].get<int32_t>(), out), CIQR_OK);
            // Sign-magnitude has two zeros (0 and 1024): encoding gives the plain one.
            if (!(item->format == DXL_FORMAT_SIGN_BIT10 && c["value"] == 0)) {
                EXPECT_EQ(std::vector<uint8_t>(out, out + item->size), bytes) << m["name"] << " " << c;
            }
        }
    }
}

TEST(DxlModel, ItemEncodeRefusesValuesTheItemCannotHold)
{
    uint8_t out[4] = {0xAA, 0xAA, 0xAA, 0xAA};
    const dxl_item_t u8 = {0, 1, DXL_FORMAT_UNSIGNED};
    const dxl_item_t s16 = {0, 2, DXL_FORMAT_SIGNED};
    const dxl_item_t b10 = {0, 2, DXL_FORMAT_SIGN_BIT10};
    const dxl_item_t absent = {0, 0, DXL_FORMAT_UNSIGNED};
    EXPECT_EQ(dxl_item_encode(&u8, 256, out), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_item_encode(&u8, -1, out), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_item_encode(&s16, 32768, out), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_item_encode(&s16, -32769, out), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_item_encode(&b10, 1024, out), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_item_encode(&b10, -1024, out), CIQR_ERR_RANGE);
    EXPECT_EQ(out[0], 0xAA);  // nothing written on error
    EXPECT_EQ(dxl_item_encode(&absent, 0, out), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_item_encode(nullptr, 0, out), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_item_encode(&u8, 255, out), CIQR_OK);
    EXPECT_EQ(out[0], 0xFF);
    EXPECT_EQ(dxl_item_decode(nullptr, out), 0);
}

}  // namespace
