// Joint limits, clamping of 12 joint targets, and validation of settings.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstring>
#include <limits>
#include <vector>

extern "C" {
#include "kin.h"
}

namespace {

void fill(float q[CIQR_NUM_JOINTS], float v)
{
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        q[i] = v;
    }
}

TEST(KinLimits, DefaultsAreValidAndInsideTheServoTravel)
{
    EXPECT_EQ(kin_limits_check(&kin_limits_default), CIQR_OK);
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        EXPECT_GE(kin_limits_default.min_deg[i], -150.0f);
        EXPECT_LE(kin_limits_default.max_deg[i], 150.0f);
        EXPECT_LT(kin_limits_default.min_deg[i], 0.0f);  // joint 0 (servo centre) is inside
        EXPECT_GT(kin_limits_default.max_deg[i], 0.0f);
    }
}

TEST(KinClamp, InsideTargetsAreUntouchedAndReportNothing)
{
    float q[CIQR_NUM_JOINTS];
    fill(q, 0.0f);
    q[CIQR_JOINT_INDEX(CIQR_LEG_RL, 2)] = -140.0f;  // exactly on a limit is inside
    q[CIQR_JOINT_INDEX(CIQR_LEG_FR, 0)] = 60.0f;
    float before[CIQR_NUM_JOINTS];
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        before[i] = q[i];
    }
    EXPECT_EQ(kin_clamp_deg(&kin_limits_default, q), 0u);
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        EXPECT_EQ(q[i], before[i]);
    }
}

TEST(KinClamp, EachJointIsClampedToItsOwnLimitAndFlagged)
{
    kin_limits_t lim = kin_limits_default;
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        lim.min_deg[i] = -10.0f - static_cast<float>(i);
        lim.max_deg[i] = 10.0f + static_cast<float>(i);
    }
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        float q[CIQR_NUM_JOINTS];
        fill(q, 1.0f);
        q[i] = 500.0f;
        EXPECT_EQ(kin_clamp_deg(&lim, q), 1u << i);
        EXPECT_EQ(q[i], lim.max_deg[i]);
        q[i] = -500.0f;
        EXPECT_EQ(kin_clamp_deg(&lim, q), 1u << i);
        EXPECT_EQ(q[i], lim.min_deg[i]);
        for (int j = 0; j < CIQR_NUM_JOINTS; ++j) {
            if (j != i) {
                EXPECT_EQ(q[j], 1.0f);
            }
        }
    }
}

TEST(KinClamp, ReportsEveryClampedJoint)
{
    float q[CIQR_NUM_JOINTS];
    fill(q, 0.0f);
    q[0] = 61.0f;    // FL hip yaw above 60
    q[4] = -91.0f;   // FR hip pitch below -90
    q[11] = 95.0f;   // RR knee above 90
    EXPECT_EQ(kin_clamp_deg(&kin_limits_default, q), (1u << 0) | (1u << 4) | (1u << 11));
    EXPECT_EQ(q[0], 60.0f);
    EXPECT_EQ(q[4], -90.0f);
    EXPECT_EQ(q[11], 90.0f);
}

TEST(KinClamp, NanBecomesServoCentreInsideTheLimits)
{
    float q[CIQR_NUM_JOINTS];
    fill(q, 0.0f);
    q[5] = std::numeric_limits<float>::quiet_NaN();
    q[6] = std::numeric_limits<float>::infinity();
    EXPECT_EQ(kin_clamp_deg(&kin_limits_default, q), (1u << 5) | (1u << 6));
    EXPECT_EQ(q[5], 0.0f);
    EXPECT_EQ(q[6], 60.0f);

    kin_limits_t lim = kin_limits_default;
    lim.min_deg[5] = 10.0f;  // a range without 0: the nearest limit
    lim.max_deg[5] = 20.0f;
    q[5] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(kin_clamp_deg(&lim, q), 1u << 5);
    EXPECT_EQ(q[5], 10.0f);
}

TEST(KinClamp, NullArgumentsDoNothing)
{
    float q[CIQR_NUM_JOINTS];
    fill(q, 999.0f);
    EXPECT_EQ(kin_clamp_deg(nullptr, q), 0u);
    EXPECT_EQ(q[0], 999.0f);
    EXPECT_EQ(kin_clamp_deg(&kin_limits_default, nullptr), 0u);
}

TEST(KinLimitsCheck, RejectsInvertedNonFiniteAndBeyondServoLimits)
{
    kin_limits_t lim = kin_limits_default;
    lim.min_deg[3] = 20.0f;
    lim.max_deg[3] = 10.0f;
    EXPECT_EQ(kin_limits_check(&lim), CIQR_ERR_RANGE);
    lim = kin_limits_default;
    lim.max_deg[7] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_EQ(kin_limits_check(&lim), CIQR_ERR_RANGE);
    lim = kin_limits_default;
    lim.min_deg[0] = -151.0f;
    EXPECT_EQ(kin_limits_check(&lim), CIQR_ERR_RANGE);
    lim = kin_limits_default;
    lim.max_deg[11] = 150.5f;
    EXPECT_EQ(kin_limits_check(&lim), CIQR_ERR_RANGE);
    EXPECT_EQ(kin_limits_check(nullptr), CIQR_ERR_ARG);
}

TEST(KinGeomCheck, RejectsNonPositiveOrNonFiniteLengths)
{
    kin_geom_t g = kin_geom_default;
    g.a1_m = 0.0f;
    EXPECT_EQ(kin_geom_check(&g), CIQR_ERR_RANGE);
    g = kin_geom_default;
    g.a3_m = -0.09f;
    EXPECT_EQ(kin_geom_check(&g), CIQR_ERR_RANGE);
    g = kin_geom_default;
    g.a2_m = std::numeric_limits<float>::infinity();
    EXPECT_EQ(kin_geom_check(&g), CIQR_ERR_RANGE);
    g = kin_geom_default;
    g.hip_keepout_m = -0.001f;
    EXPECT_EQ(kin_geom_check(&g), CIQR_ERR_RANGE);
    g.hip_keepout_m = 0.0f;
    EXPECT_EQ(kin_geom_check(&g), CIQR_OK);
    EXPECT_EQ(kin_geom_check(nullptr), CIQR_ERR_ARG);
}

// The firmware's slew limit clamps joint by joint with kin_clamp_joint_deg();
// it must give kin_clamp_deg()'s values bit for bit, and kin_clamp_deg() must
// flag exactly the joints it changed (NaN included), on edges and on noise.
TEST(KinLimits, ClampJointIsClampDegJointByJoint)
{
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    std::vector<float> values = {nan, -nan, inf, -inf, 0.0f, -0.0f, 1e-30f, -1e-30f, 1e30f, -1e30f};
    for (int i = 0; i < CIQR_NUM_JOINTS; i++) {
        for (float lim : {kin_limits_default.min_deg[i], kin_limits_default.max_deg[i]}) {
            values.push_back(lim);
            values.push_back(std::nextafter(lim, -inf));
            values.push_back(std::nextafter(lim, inf));
        }
    }
    uint32_t rng = 99u;
    for (int k = 0; k < 2000; k++) {
        rng = rng * 1664525u + 1013904223u;
        values.push_back(static_cast<float>(static_cast<int32_t>(rng >> 8) % 40000) * 0.01f - 200.0f);
    }
    for (size_t start = 0; start + CIQR_NUM_JOINTS <= values.size(); start++) {
        float q[CIQR_NUM_JOINTS];
        std::copy(values.begin() + static_cast<long>(start), values.begin() + static_cast<long>(start) + CIQR_NUM_JOINTS, q);
        float in[CIQR_NUM_JOINTS];
        std::copy(q, q + CIQR_NUM_JOINTS, in);
        const uint16_t clamped = kin_clamp_deg(&kin_limits_default, q);
        for (unsigned j = 0; j < CIQR_NUM_JOINTS; j++) {
            const float one = kin_clamp_joint_deg(&kin_limits_default, j, in[j]);
            uint32_t a, b;
            std::memcpy(&a, &one, 4);
            std::memcpy(&b, &q[j], 4);
            ASSERT_EQ(a, b) << start << " " << j;
            const bool changed = std::isnan(in[j]) || std::memcmp(&in[j], &q[j], 4) != 0;
            ASSERT_EQ(((clamped >> j) & 1u) != 0u, changed) << start << " " << j;
            ASSERT_GE(q[j], kin_limits_default.min_deg[j]);
            ASSERT_LE(q[j], kin_limits_default.max_deg[j]);
        }
    }
}

}  // namespace
