// Message codec: round trips, the encoder refusing what the decoder refuses,
// buffer and argument checks, strings, the type table, centi-degrees.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

extern "C" {
#include "link.h"
}

namespace {

using Bytes = std::vector<uint8_t>;

link_msg_t blank(uint8_t type)
{
    link_msg_t m;
    std::memset(&m, 0, sizeof m);
    m.type = type;
    return m;
}

Bytes enc(const link_msg_t &m, ciqr_err_t expect = CIQR_OK)
{
    uint8_t buf[LINK_MAX_PAYLOAD_LEN];
    const link_result_t r = link_msg_encode(&m, buf, sizeof buf);
    EXPECT_EQ(r.err, expect) << "type " << int(m.type);
    if (r.err != CIQR_OK) {
        EXPECT_EQ(r.len, 0u);
    }
    return Bytes(buf, buf + r.len);
}

// Encode, decode, encode again: the same bytes, and the decoder accepts them.
Bytes round_trip(const link_msg_t &m, link_msg_t *back = nullptr)
{
    const Bytes a = enc(m);
    link_msg_t d;
    EXPECT_EQ(link_msg_decode(m.type, a.data(), a.size(), &d), CIQR_OK) << "type " << int(m.type);
    EXPECT_EQ(d.type, m.type);
    EXPECT_EQ(enc(d), a) << "type " << int(m.type);
    if (back != nullptr) {
        *back = d;
    }
    return a;
}

link_msg_t telemetry()
{
    link_msg_t m = blank(LINK_MSG_TELEMETRY);
    link_telemetry_t &t = m.as.telemetry;
    t.time_ms = 0x01020304u;
    t.imu_time_us = 0xA0B0C0D0u;
    t.mode = LINK_MODE_SLMIC;
    t.armed = true;
    t.imu_injected = true;
    t.damaged_legs = 0x2;
    t.pos_source = LINK_POS_SIMULATOR;
    t.damaged_joints = 0x038;
    t.servo_responding = 0xFC7;
    t.servo_fault = 0x038;
    for (int i = 0; i < 3; i++) {
        t.gyro_dps[i] = 1.5f * static_cast<float>(i + 1);
        t.accel_g[i] = -0.25f * static_cast<float>(i);
        t.mag_ut[i] = 40.0f - static_cast<float>(i);
    }
    t.yaw_deg = -179.5f;
    t.slmic_state = 3;
    t.slmic_action = LINK_SLMIC_NONE;
    t.slmic_reward = -10.0f;
    t.slmic_step = 123456;
    t.wm1_deg = 9.0f;
    t.wm2_deg = 6.0f;
    for (int j = 0; j < CIQR_NUM_JOINTS; j++) {
        t.goal_cdeg[j] = static_cast<int16_t>(j * 1000 - 6000);
        t.present_cdeg[j] = j == 4 ? LINK_CDEG_INVALID : static_cast<int16_t>(j * 999 - 6000);
    }
    t.rx_version = 0xFFFF;
    t.ahrs_flags = 0x00029801u;
    t.gyro_bias_dps[2] = -0.25f;
    t.bias_confidence = 0.5f;
    t.mag_state = 2;
    return m;
}

static_assert(LINK_FRAME_BUF_LEN(LINK_TELEMETRY_LEN) <= LINK_FRAME_MAX_ENCODED_LEN / 2,
              "a telemetry frame stays well under the maximum frame");

TEST(LinkMsg, TelemetryRoundTripsFieldByFieldAt175Bytes)
{
    const link_msg_t m = telemetry();
    link_msg_t d;
    const Bytes a = round_trip(m, &d);
    EXPECT_EQ(a.size(), LINK_TELEMETRY_LEN);
    const link_telemetry_t &t = d.as.telemetry;
    EXPECT_EQ(t.time_ms, 0x01020304u);
    EXPECT_EQ(t.imu_time_us, 0xA0B0C0D0u);
    EXPECT_EQ(t.mode, LINK_MODE_SLMIC);
    EXPECT_TRUE(t.armed);
    EXPECT_FALSE(t.mag_valid);
    EXPECT_FALSE(t.lockstep);
    EXPECT_TRUE(t.imu_injected);
    EXPECT_EQ(t.servo_responding, 0xFC7);
    EXPECT_EQ(t.gyro_dps[2], 4.5f);
    EXPECT_EQ(t.mag_ut[1], 39.0f);
    EXPECT_EQ(t.yaw_deg, -179.5f);
    EXPECT_EQ(t.slmic_action, LINK_SLMIC_NONE);
    EXPECT_EQ(t.slmic_step, 123456u);
    EXPECT_EQ(t.goal_cdeg[0], -6000);
    EXPECT_EQ(t.present_cdeg[4], LINK_CDEG_INVALID);
    EXPECT_EQ(t.rx_version, 0xFFFF);
    // Spot-check the wire layout itself (README 4.15 offsets).
    EXPECT_EQ(a[0], 0x04);
    EXPECT_EQ(a[3], 0x01);
    EXPECT_EQ(a[8], LINK_MODE_SLMIC);
    EXPECT_EQ(a[9], 0x09); // ARMED | IMU_INJECTED
    EXPECT_EQ(a[11], LINK_POS_SIMULATOR);
    EXPECT_EQ(a[74], 3);
    EXPECT_EQ(a[75], 0xFF);
    EXPECT_EQ(a[92], static_cast<uint8_t>(-6000 & 0xFF));
    EXPECT_EQ(a[93], static_cast<uint8_t>((-6000 >> 8) & 0xFF));
    EXPECT_EQ(a[150], 0xFF);
    EXPECT_EQ(a[151], 0xFF);
    EXPECT_EQ(t.ahrs_flags, 0x00029801u);
    EXPECT_EQ(t.gyro_bias_dps[2], -0.25f);
    EXPECT_EQ(t.bias_confidence, 0.5f);
    EXPECT_EQ(t.mag_state, 2);
    EXPECT_EQ(a[154], 0x01);
    EXPECT_EQ(a[156], 0x02);
    EXPECT_EQ(a[174], 2);
}

TEST(LinkMsg, TelemetryMagStateAbove3IsRefused)
{
    link_msg_t m = telemetry();
    m.as.telemetry.mag_state = 4;
    uint8_t buf[LINK_TELEMETRY_LEN];
    EXPECT_EQ(link_telemetry_encode(&m.as.telemetry, buf, sizeof buf).err, CIQR_ERR_RANGE);
}

TEST(LinkMsg, TelemetryCarriesNanAndInfinityBitForBit)
{
    link_msg_t m = telemetry();
    const uint32_t nan_bits = 0x7FC01234u;
    float nan_value;
    std::memcpy(&nan_value, &nan_bits, 4);
    m.as.telemetry.roll_deg = nan_value;
    m.as.telemetry.pos_x_m = std::numeric_limits<float>::infinity();
    m.as.telemetry.slmic_reward = -0.0f;
    link_msg_t d;
    round_trip(m, &d);
    uint32_t bits;
    std::memcpy(&bits, &d.as.telemetry.roll_deg, 4);
    EXPECT_EQ(bits, nan_bits);
    EXPECT_TRUE(std::isinf(d.as.telemetry.pos_x_m));
    EXPECT_TRUE(std::signbit(d.as.telemetry.slmic_reward));
}

TEST(LinkMsg, EveryMessageTypeRoundTrips)
{
    std::vector<link_msg_t> all;
    for (uint8_t t : {LINK_MSG_INFO_REQ, LINK_MSG_PARAM_SAVE, LINK_MSG_PARAM_RESET, LINK_MSG_QTABLE_GET,
                      LINK_MSG_QTABLE_SAVE, LINK_MSG_ARM, LINK_MSG_DISARM}) {
        all.push_back(blank(t));
    }
    link_msg_t m = blank(LINK_MSG_INFO);
    m.as.info.protocol_version = LINK_PROTOCOL_VERSION;
    std::strcpy(m.as.info.board, "nucleo_f446re");
    m.as.info.mode = LINK_MODE_SEQUENCE;
    m.as.info.reset_reason = LINK_RESET_UNKNOWN;
    m.as.info.servo_fault = LINK_JOINT_MASK_ALL;
    all.push_back(m);
    m = blank(LINK_MSG_PARAM_DESC_REQ);
    m.as.param_desc_req.index = 65535;
    all.push_back(m);
    m = blank(LINK_MSG_PARAM_DESC);
    m.as.param_desc.index = 1;
    m.as.param_desc.count = 2;
    m.as.param_desc.type = LINK_VALUE_I32;
    m.as.param_desc.flags = LINK_PARAM_FLAGS_ALL;
    m.as.param_desc.min_value.i32 = INT32_MIN;
    m.as.param_desc.max_value.i32 = INT32_MAX;
    m.as.param_desc.default_value.i32 = -1;
    std::strcpy(m.as.param_desc.name, "x");
    std::memset(m.as.param_desc.description, 'd', LINK_PARAM_DESCRIPTION_MAX_LEN);
    all.push_back(m);
    m = blank(LINK_MSG_PARAM_GET);
    m.as.param_get.index = LINK_PARAM_BY_NAME;
    std::strcpy(m.as.param_get.name, "gait.trot.period_s");
    all.push_back(m);
    m = blank(LINK_MSG_PARAM_SET);
    m.as.param_set.index = 3;
    m.as.param_set.value.type = LINK_VALUE_F32;
    m.as.param_set.value.as.f32 = -1e-30f;
    all.push_back(m);
    m = blank(LINK_MSG_PARAM_VALUE);
    m.as.param_value.value.type = LINK_VALUE_BOOL;
    m.as.param_value.value.as.b = true;
    all.push_back(m);
    for (uint8_t t : {LINK_MSG_QTABLE, LINK_MSG_QTABLE_SET}) {
        m = blank(t);
        m.as.qtable.len = LINK_QTABLE_MAX_LEN;
        for (size_t i = 0; i < LINK_QTABLE_MAX_LEN; i++) {
            m.as.qtable.blob[i] = static_cast<uint8_t>(i * 31);
        }
        all.push_back(m);
    }
    m = blank(LINK_MSG_LIBRARY_GET);
    m.as.library_get.key = LINK_LIBRARY_KEY_INDEX;
    all.push_back(m);
    for (uint8_t t : {LINK_MSG_LIBRARY, LINK_MSG_LIBRARY_SET}) {
        m = blank(t);
        m.as.library.key = 0x2Cu;
        m.as.library.len = LINK_LIBRARY_MAX_LEN;
        for (size_t i = 0; i < LINK_LIBRARY_MAX_LEN; i++) {
            m.as.library.blob[i] = static_cast<uint8_t>(i * 37);
        }
        all.push_back(m);
    }
    m = blank(LINK_MSG_MODE_SET);
    m.as.mode_set.mode = LINK_MODE_MUD;
    all.push_back(m);
    m = blank(LINK_MSG_DAMAGE_SET);
    m.as.damage_set.legs = LINK_LEG_MASK_ALL;
    m.as.damage_set.joints = LINK_JOINT_MASK_ALL;
    all.push_back(m);
    m = blank(LINK_MSG_SEQUENCE_SET);
    m.as.sequence_set.step_ms = 65535;
    for (size_t s = 0; s < LINK_SEQUENCE_STEPS; s++) {
        for (size_t j = 0; j < CIQR_NUM_JOINTS; j++) {
            m.as.sequence_set.angle_cdeg[s][j] = static_cast<int16_t>(-32767 + static_cast<int>(s * 12 + j) * 1000);
        }
    }
    all.push_back(m);
    m = blank(LINK_MSG_TELEMETRY_CONFIG);
    m.as.telemetry_config.rate_hz = 1000;
    all.push_back(m);
    m = blank(LINK_MSG_POSITION_FIX);
    m.as.position_fix.x_m = 3.25f;
    m.as.position_fix.quality = 100;
    m.as.position_fix.source = LINK_POS_EXTERNAL;
    m.as.position_fix.heading_valid = true;
    all.push_back(m);
    m = blank(LINK_MSG_SENSOR_INJECT);
    m.as.sensor_inject.mag_valid = true;
    m.as.sensor_inject.accel_g[2] = 1.0f;
    m.as.sensor_inject.mag_ut[0] = -48.0f;
    all.push_back(m);
    m = blank(LINK_MSG_TIME_STEP);
    m.as.time_step.advance_us = LINK_TIME_STEP_MAX_US; /* the largest: the work bound */
    all.push_back(m);
    m = blank(LINK_MSG_ACK);
    m.as.ack.type = 0x99;
    m.as.ack.err = 200; // codes appended to ciqr_err.h later still decode
    m.as.ack.detail = 0x12345678u;
    all.push_back(m);
    all.push_back(telemetry());
    m = blank(LINK_MSG_EVENT);
    m.as.event.code = LINK_EVENT_SERVO_FAULT;
    m.as.event.arg = 12;
    m.as.event.detail = LINK_SERVO_FAULT_HARDWARE | (0x20u << 8);
    std::strcpy(m.as.event.text, "overheat");
    all.push_back(m);

    std::vector<bool> seen(256, false);
    for (const auto &msg : all) {
        round_trip(msg);
        seen[msg.type] = true;
    }
    for (int t = 0; t < 256; t++) {
        EXPECT_EQ(seen[t], link_type_known(static_cast<uint8_t>(t))) << "type " << t;
    }
}

TEST(LinkMsg, EncoderRefusesWhatTheDecoderWouldRefuse)
{
    link_msg_t m = blank(LINK_MSG_MODE_SET);
    m.as.mode_set.mode = LINK_MODE_COUNT;
    enc(m, CIQR_ERR_RANGE);

    m = telemetry();
    m.as.telemetry.servo_fault = 0x1000;
    enc(m, CIQR_ERR_RANGE);
    m = telemetry();
    m.as.telemetry.pos_source = 4;
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_DAMAGE_SET);
    m.as.damage_set.legs = 0x10;
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_PARAM_DESC);
    m.as.param_desc.count = 1;
    m.as.param_desc.type = LINK_VALUE_F32;
    m.as.param_desc.min_value.f32 = 1.0f;
    m.as.param_desc.max_value.f32 = 0.0f;
    enc(m, CIQR_ERR_RANGE);
    m.as.param_desc.max_value.f32 = 2.0f;
    m.as.param_desc.default_value.f32 = 3.0f;
    enc(m, CIQR_ERR_RANGE);
    m.as.param_desc.default_value.f32 = 1.5f;
    enc(m, CIQR_OK);
    m.as.param_desc.type = LINK_VALUE_COUNT;
    enc(m, CIQR_ERR_TYPE);
    m.as.param_desc.type = LINK_VALUE_F32;
    m.as.param_desc.flags = 0x08;
    enc(m, CIQR_ERR_FORMAT);
    m.as.param_desc.flags = 0;
    m.as.param_desc.index = 1;
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_PARAM_SET);
    m.as.param_set.index = 1;
    std::strcpy(m.as.param_set.name, "a");
    enc(m, CIQR_ERR_FORMAT); // an index and a name
    m.as.param_set.index = LINK_PARAM_BY_NAME;
    m.as.param_set.value.type = 17;
    enc(m, CIQR_ERR_TYPE);
    m.as.param_set.value.type = LINK_VALUE_F32;
    m.as.param_set.value.as.f32 = std::numeric_limits<float>::quiet_NaN();
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_SENSOR_INJECT);
    m.as.sensor_inject.gyro_dps[1] = std::numeric_limits<float>::infinity();
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_POSITION_FIX);
    m.as.position_fix.source = LINK_POS_EXTERNAL;
    m.as.position_fix.quality = 101;
    enc(m, CIQR_ERR_RANGE);
    m.as.position_fix.quality = 0;
    m.as.position_fix.source = LINK_POS_ODOMETRY;
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_SEQUENCE_SET);
    enc(m, CIQR_ERR_RANGE); // step_ms 0
    m.as.sequence_set.step_ms = 200;
    m.as.sequence_set.angle_cdeg[4][11] = LINK_CDEG_INVALID;
    enc(m, CIQR_ERR_RANGE);

    m = blank(LINK_MSG_EVENT);
    m.as.event.code = LINK_EVENT_SERVO_RECOVERED;
    m.as.event.arg = 13;
    enc(m, CIQR_ERR_RANGE);
    m.as.event.code = LINK_EVENT_COUNT;
    enc(m, CIQR_ERR_RANGE);
    m.as.event.code = LINK_EVENT_LOG;
    m.as.event.arg = LINK_LOG_ERROR;
    m.as.event.text[0] = '\n';
    enc(m, CIQR_ERR_FORMAT);

    m = blank(LINK_MSG_INFO);
    m.as.info.protocol_version = LINK_PROTOCOL_VERSION + 1;
    enc(m, CIQR_ERR_VERSION);

    m = blank(LINK_MSG_QTABLE_SET);
    m.as.qtable.len = LINK_QTABLE_MAX_LEN + 1;
    enc(m, CIQR_ERR_FORMAT);

    m = blank(LINK_MSG_LIBRARY_SET);
    m.as.library.len = LINK_LIBRARY_MAX_LEN + 1;
    enc(m, CIQR_ERR_FORMAT);

    m = blank(0x12);
    enc(m, CIQR_ERR_UNKNOWN);
}

TEST(LinkMsg, UnterminatedStringFieldsAreRefusedWithoutReadingPastThem)
{
    link_msg_t m = blank(LINK_MSG_PARAM_GET);
    m.as.param_get.index = LINK_PARAM_BY_NAME;
    std::memset(m.as.param_get.name, 'a', sizeof m.as.param_get.name); // no NUL at all
    enc(m, CIQR_ERR_FORMAT);
    m.as.param_get.name[LINK_PARAM_NAME_MAX_LEN] = '\0'; // exactly 24 characters: fine
    link_msg_t d;
    const Bytes a = round_trip(m, &d);
    EXPECT_EQ(std::strlen(d.as.param_get.name), LINK_PARAM_NAME_MAX_LEN);
    EXPECT_EQ(a[2 + LINK_PARAM_NAME_MAX_LEN - 1], 'a'); // no terminator on the wire

    m = blank(LINK_MSG_EVENT);
    m.as.event.code = LINK_EVENT_LOG;
    std::memset(m.as.event.text, 'x', sizeof m.as.event.text);
    enc(m, CIQR_ERR_FORMAT);
    m.as.event.text[LINK_EVENT_TEXT_MAX_LEN] = '\0';
    EXPECT_EQ(round_trip(m).size(), LINK_EVENT_MIN_LEN + LINK_EVENT_TEXT_MAX_LEN);

    m = blank(LINK_MSG_INFO);
    m.as.info.protocol_version = LINK_PROTOCOL_VERSION;
    std::memset(m.as.info.board, 'b', sizeof m.as.info.board);
    enc(m, CIQR_ERR_FORMAT);
}

TEST(LinkMsg, DecodedStringsAreAlwaysTerminated)
{
    link_msg_t m = blank(LINK_MSG_INFO);
    m.as.info.protocol_version = LINK_PROTOCOL_VERSION;
    std::memset(m.as.info.board, 'Z', LINK_BOARD_MAX_LEN);
    const Bytes a = enc(m);
    link_msg_t d;
    std::memset(&d, 0x7F, sizeof d);
    ASSERT_EQ(link_msg_decode(LINK_MSG_INFO, a.data(), a.size(), &d), CIQR_OK);
    EXPECT_EQ(d.as.info.board[LINK_BOARD_MAX_LEN], '\0');
    EXPECT_EQ(std::strlen(d.as.info.board), LINK_BOARD_MAX_LEN);
}

TEST(LinkMsg, InfoOfAnotherVersionGivesOnlyItsFrozenFields)
{
    const uint8_t v2[] = {2, 7, 8, 9, 0xAA, 0xBB}; // a future layout: any length
    link_info_t info;
    std::memset(&info, 0, sizeof info);
    EXPECT_EQ(link_info_decode(v2, sizeof v2, &info), CIQR_ERR_VERSION);
    EXPECT_EQ(info.protocol_version, 2);
    EXPECT_EQ(info.fw_major, 7);
    EXPECT_EQ(info.fw_minor, 8);
    EXPECT_EQ(info.fw_patch, 9);
    EXPECT_EQ(link_info_decode(v2, 3, &info), CIQR_ERR_FORMAT);
}

TEST(LinkMsg, EncodersNeedRoomAndPointers)
{
    std::vector<link_msg_t> msgs = {telemetry()};
    link_msg_t e = blank(LINK_MSG_EVENT);
    e.as.event.code = LINK_EVENT_LOG;
    std::strcpy(e.as.event.text, "hello");
    msgs.push_back(e);
    link_msg_t q = blank(LINK_MSG_QTABLE);
    q.as.qtable.len = 264;
    msgs.push_back(q);
    link_msg_t a = blank(LINK_MSG_ACK);
    msgs.push_back(a);
    uint8_t buf[LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN)];
    for (const auto &m : msgs) {
        const size_t need = enc(m).size();
        EXPECT_EQ(link_msg_encode(&m, buf, need - 1).err, CIQR_ERR_NO_SPACE) << int(m.type);
        EXPECT_EQ(link_msg_encode(&m, buf, need).err, CIQR_OK) << int(m.type);
        EXPECT_EQ(link_msg_encode(&m, nullptr, need).err, CIQR_ERR_ARG);
        EXPECT_EQ(link_msg_encode_frame(&m, 1, 0, buf, LINK_FRAME_BUF_LEN(need) - 1).err, CIQR_ERR_NO_SPACE);
        EXPECT_EQ(link_msg_encode_frame(&m, 1, 0, buf, LINK_FRAME_BUF_LEN(need)).err, CIQR_OK);
    }
    EXPECT_EQ(link_msg_encode(nullptr, buf, sizeof buf).err, CIQR_ERR_ARG);
    EXPECT_EQ(link_msg_encode_frame(nullptr, 0, 0, buf, sizeof buf).err, CIQR_ERR_ARG);
    EXPECT_EQ(link_msg_encode_frame(&a, 0, 0, buf, 3).err, CIQR_ERR_NO_SPACE);
    EXPECT_EQ(link_telemetry_encode(nullptr, buf, sizeof buf).err, CIQR_ERR_ARG);
    link_msg_t d;
    EXPECT_EQ(link_msg_decode(LINK_MSG_ACK, nullptr, 6, &d), CIQR_ERR_ARG);
    EXPECT_EQ(link_msg_decode(LINK_MSG_ACK, buf, 6, nullptr), CIQR_ERR_ARG);
    EXPECT_EQ(link_msg_decode(LINK_MSG_ARM, nullptr, 0, &d), CIQR_OK);
    EXPECT_EQ(link_telemetry_decode(buf, LINK_TELEMETRY_LEN, nullptr), CIQR_ERR_ARG);
}

TEST(LinkMsg, EveryTypeRefusesAPayloadOfTheWrongLength)
{
    for (int t = 0; t < 256; t++) {
        const uint8_t type = static_cast<uint8_t>(t);
        uint8_t filler[LINK_MAX_PAYLOAD_LEN + 1] = {0};
        filler[0] = type == LINK_MSG_INFO ? LINK_PROTOCOL_VERSION : 0; // else INFO stops at VERSION
        link_msg_t d;
        if (!link_type_known(type)) {
            EXPECT_EQ(link_msg_decode(type, filler, 0, &d), CIQR_ERR_UNKNOWN) << t;
            EXPECT_EQ(link_response_type(type), 0u) << t;
            continue;
        }
        // The lengths a type does not refuse as FORMAT (other errors may follow from the filler).
        size_t accepted = 0;
        for (size_t n = 0; n <= LINK_MAX_PAYLOAD_LEN + 1; n++) {
            if (link_msg_decode(type, filler, n, &d) != CIQR_ERR_FORMAT) {
                accepted++;
            }
        }
        // EVENT takes 10..58 bytes, QTABLE one length per len field, every other type one length.
        EXPECT_EQ(accepted, type == LINK_MSG_EVENT ? LINK_EVENT_TEXT_MAX_LEN + 1u : 1u) << t;
    }
}

TEST(LinkMsg, ResponseTypesFollowTheTable)
{
    EXPECT_EQ(link_response_type(LINK_MSG_INFO_REQ), LINK_MSG_INFO);
    EXPECT_EQ(link_response_type(LINK_MSG_PARAM_DESC_REQ), LINK_MSG_PARAM_DESC);
    EXPECT_EQ(link_response_type(LINK_MSG_PARAM_GET), LINK_MSG_PARAM_VALUE);
    EXPECT_EQ(link_response_type(LINK_MSG_QTABLE_GET), LINK_MSG_QTABLE);
    for (uint8_t t : {LINK_MSG_PARAM_SET, LINK_MSG_PARAM_SAVE, LINK_MSG_PARAM_RESET, LINK_MSG_QTABLE_SET,
                      LINK_MSG_QTABLE_SAVE, LINK_MSG_MODE_SET, LINK_MSG_ARM, LINK_MSG_DISARM, LINK_MSG_DAMAGE_SET,
                      LINK_MSG_SEQUENCE_SET, LINK_MSG_TELEMETRY_CONFIG, LINK_MSG_POSITION_FIX,
                      LINK_MSG_SENSOR_INJECT, LINK_MSG_TIME_STEP}) {
        EXPECT_EQ(link_response_type(t), LINK_MSG_ACK) << int(t);
    }
    for (uint8_t t : {LINK_MSG_ACK, LINK_MSG_INFO, LINK_MSG_TELEMETRY, LINK_MSG_EVENT}) {
        EXPECT_EQ(link_response_type(t), 0u) << int(t);
    }
    // A typed response is its request's type with the top bit set.
    for (uint8_t t : {LINK_MSG_INFO_REQ, LINK_MSG_PARAM_DESC_REQ, LINK_MSG_PARAM_GET, LINK_MSG_QTABLE_GET}) {
        EXPECT_EQ(link_response_type(t), t | 0x80u);
    }
}

TEST(LinkMsg, TimeStepAboveTheWorkBoundIsRefusedWithRange)
{
    uint8_t p[4];
    link_time_step_t m{};
    for (uint32_t advance : {LINK_TIME_STEP_MAX_US + 1u, 0x7FFFFFFFu, 0xFFFFFFFFu}) {
        p[0] = (uint8_t)advance;
        p[1] = (uint8_t)(advance >> 8);
        p[2] = (uint8_t)(advance >> 16);
        p[3] = (uint8_t)(advance >> 24);
        EXPECT_EQ(link_time_step_decode(p, sizeof p, &m), CIQR_ERR_RANGE) << advance;
        m.advance_us = advance;
        EXPECT_EQ(link_time_step_encode(&m, p, sizeof p).err, CIQR_ERR_RANGE) << advance;
    }
    m.advance_us = LINK_TIME_STEP_MAX_US;
    ASSERT_EQ(link_time_step_encode(&m, p, sizeof p).err, CIQR_OK);
    EXPECT_EQ(link_time_step_decode(p, sizeof p, &m), CIQR_OK);
    EXPECT_EQ(m.advance_us, LINK_TIME_STEP_MAX_US);
}

TEST(LinkMsg, CentiDegreesRoundSaturateAndMarkNan)
{
    EXPECT_EQ(link_cdeg_from_deg(std::numeric_limits<float>::quiet_NaN()), LINK_CDEG_INVALID);
    EXPECT_EQ(link_cdeg_from_deg(std::numeric_limits<float>::infinity()), 32767);
    EXPECT_EQ(link_cdeg_from_deg(-std::numeric_limits<float>::infinity()), -32767);
    EXPECT_EQ(link_cdeg_from_deg(-400.0f), -32767); // never the invalid marker
    EXPECT_EQ(link_cdeg_from_deg(0.125f), 13);      // 12.5 rounds away from zero
    EXPECT_EQ(link_cdeg_from_deg(-0.125f), -13);
    EXPECT_TRUE(std::isnan(link_deg_from_cdeg(LINK_CDEG_INVALID)));
    for (int c = -32767; c <= 32767; c++) {
        const float deg = link_deg_from_cdeg(static_cast<int16_t>(c));
        ASSERT_EQ(link_cdeg_from_deg(deg), c) << c;
    }
}

} // namespace

// The firmware's decoder (link_request_decode, ctrl_link.c) is link_msg_decode
// for every host -> firmware type, payload length by payload length (results
// and decoded messages alike), and refuses every firmware -> host type as
// unknown, whatever its payload: the firmware never takes its own messages.
TEST(LinkMsg, RequestDecodeIsMsgDecodeForRequestsAndRefusesReplies)
{
    uint8_t pattern[LINK_MAX_PAYLOAD_LEN + 1];
    for (size_t i = 0; i < sizeof pattern; i++) {
        pattern[i] = static_cast<uint8_t>(i * 7u + 1u);
    }
    size_t decoded = 0;
    for (int t = 0; t < 256; t++) {
        const uint8_t type = static_cast<uint8_t>(t);
        for (size_t n = 0; n <= LINK_MAX_PAYLOAD_LEN + 1; n++) {
            for (const uint8_t *p : {static_cast<const uint8_t *>(pattern), static_cast<const uint8_t *>(nullptr)}) {
                if (p == nullptr && n > 0) {
                    continue;
                }
                link_msg_t a, b;
                std::memset(&a, 0xA5, sizeof a);
                std::memset(&b, 0xA5, sizeof b);
                const ciqr_err_t ra = link_request_decode(type, p, n, &a);
                if ((type & 0x80u) != 0u) {
                    EXPECT_EQ(ra, CIQR_ERR_UNKNOWN) << t << " " << n;
                    continue;
                }
                ASSERT_EQ(ra, link_msg_decode(type, p, n, &b)) << t << " " << n;
                if (ra == CIQR_OK) {
                    EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << t << " " << n;
                    decoded++;
                }
            }
        }
    }
    EXPECT_GT(decoded, 10u); // most request types decode at their length
    link_msg_t d;
    EXPECT_EQ(link_request_decode(LINK_MSG_MODE_SET, pattern, 1, nullptr), CIQR_ERR_ARG);
    EXPECT_EQ(link_request_decode(LINK_MSG_MODE_SET, nullptr, 1, &d), CIQR_ERR_ARG);
    // A reply type that link_msg_decode takes is still refused.
    Bytes ack = round_trip(blank(LINK_MSG_ACK));
    EXPECT_EQ(link_request_decode(LINK_MSG_ACK, ack.data(), ack.size(), &d), CIQR_ERR_UNKNOWN);
}
