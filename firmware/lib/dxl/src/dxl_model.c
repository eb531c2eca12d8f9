/* Servo models: control-table addresses, ranges and units from the ROBOTIS
 * e-manual pages of each servo, and the conversions built on them.
 *
 * XL-320 (model 350): joint mode 0..1023 over 300 degrees, centre 512.
 * X series XL430-W250 (1060) and XM430-W350 (1020): position mode 0..4095
 * over 360 degrees, centre 2048. The two X servos share their addresses; the
 * XM430 reports Present Current where the XL430 reports Present Load.
 */
#include <string.h>

#include "ciqr_fcmp.h"
#include "dxl.h"

#define U DXL_FORMAT_UNSIGNED
#define S DXL_FORMAT_SIGNED
#define B10 DXL_FORMAT_SIGN_BIT10

const dxl_model_t dxl_model_xl320 = {
    .model_number = DXL_MODEL_NUMBER_XL320,
    .name = "XL-320",
    .items =
        {
            [DXL_ITEM_MODEL_NUMBER] = {0, 2, U},
            [DXL_ITEM_FIRMWARE_VERSION] = {2, 1, U},
            [DXL_ITEM_ID] = {3, 1, U},
            [DXL_ITEM_BAUD_RATE] = {4, 1, U},
            [DXL_ITEM_RETURN_DELAY_TIME] = {5, 1, U},
            [DXL_ITEM_MIN_POSITION_LIMIT] = {6, 2, U}, /* CW Angle Limit */
            [DXL_ITEM_MAX_POSITION_LIMIT] = {8, 2, U}, /* CCW Angle Limit */
            [DXL_ITEM_OPERATING_MODE] = {11, 1, U},    /* Control Mode */
            [DXL_ITEM_TEMPERATURE_LIMIT] = {12, 1, U},
            [DXL_ITEM_MIN_VOLTAGE_LIMIT] = {13, 1, U},
            [DXL_ITEM_MAX_VOLTAGE_LIMIT] = {14, 1, U},
            [DXL_ITEM_STATUS_RETURN_LEVEL] = {17, 1, U},
            [DXL_ITEM_SHUTDOWN] = {18, 1, U},
            [DXL_ITEM_TORQUE_ENABLE] = {24, 1, U},
            [DXL_ITEM_LED] = {25, 1, U},
            [DXL_ITEM_GOAL_POSITION] = {30, 2, U},
            [DXL_ITEM_GOAL_VELOCITY] = {32, 2, B10}, /* Moving Speed */
            [DXL_ITEM_PRESENT_POSITION] = {37, 2, U},
            [DXL_ITEM_PRESENT_VELOCITY] = {39, 2, B10}, /* Present Speed */
            [DXL_ITEM_PRESENT_LOAD] = {41, 2, B10},
            [DXL_ITEM_PRESENT_VOLTAGE] = {45, 1, U},
            [DXL_ITEM_PRESENT_TEMPERATURE] = {46, 1, U},
            [DXL_ITEM_REGISTERED_INSTRUCTION] = {47, 1, U},
            [DXL_ITEM_MOVING] = {49, 1, U},
            [DXL_ITEM_HARDWARE_ERROR_STATUS] = {50, 1, U},
        },
    .position_min_ticks = 0,
    .position_max_ticks = 1023,
    .position_center_ticks = 512,
    .ticks_per_deg = 1024.0f / 300.0f,
    .velocity_rpm_per_lsb = 0.111f,
    .load_percent_per_lsb = 0.1f,
    .current_ma_per_lsb = 0.0f,
    .voltage_v_per_lsb = 0.1f,
    .return_delay_us_per_lsb = 2,
    /* Hardware Error Status(50) holds the alarm-shutdown conditions, laid out
     * as Shutdown(18): bit 0 overload, bit 1 overheating, bit 2 input voltage.
     * (The page's voltage-limit text says "0x10" for input voltage; its
     * Shutdown table and the default Shutdown value 3 = overload|overheating
     * both say bit 2, which is what is used here.) */
    .hw_input_voltage = 0x04u,
    .hw_overheating = 0x02u,
    .hw_motor_encoder = 0u,
    .hw_electrical_shock = 0u,
    .hw_overload = 0x01u,
    .n_baud_rates = 4,
    .baud_rates_bps = {9600u, 57600u, 115200u, 1000000u},
};

/* X-series items shared by XL430-W250 and XM430-W350. */
#define X_COMMON_ITEMS                                     \
    [DXL_ITEM_MODEL_NUMBER] = {0, 2, U},                   \
    [DXL_ITEM_FIRMWARE_VERSION] = {6, 1, U},               \
    [DXL_ITEM_ID] = {7, 1, U},                             \
    [DXL_ITEM_BAUD_RATE] = {8, 1, U},                      \
    [DXL_ITEM_RETURN_DELAY_TIME] = {9, 1, U},              \
    [DXL_ITEM_OPERATING_MODE] = {11, 1, U},                \
    [DXL_ITEM_TEMPERATURE_LIMIT] = {31, 1, U},             \
    [DXL_ITEM_MAX_VOLTAGE_LIMIT] = {32, 2, U},             \
    [DXL_ITEM_MIN_VOLTAGE_LIMIT] = {34, 2, U},             \
    [DXL_ITEM_MAX_POSITION_LIMIT] = {48, 4, U},            \
    [DXL_ITEM_MIN_POSITION_LIMIT] = {52, 4, U},            \
    [DXL_ITEM_SHUTDOWN] = {63, 1, U},                      \
    [DXL_ITEM_TORQUE_ENABLE] = {64, 1, U},                 \
    [DXL_ITEM_LED] = {65, 1, U},                           \
    [DXL_ITEM_STATUS_RETURN_LEVEL] = {68, 1, U},           \
    [DXL_ITEM_REGISTERED_INSTRUCTION] = {69, 1, U},        \
    [DXL_ITEM_HARDWARE_ERROR_STATUS] = {70, 1, U},         \
    [DXL_ITEM_GOAL_VELOCITY] = {104, 4, S},                \
    [DXL_ITEM_GOAL_POSITION] = {116, 4, S},                \
    [DXL_ITEM_MOVING] = {122, 1, U},                       \
    [DXL_ITEM_PRESENT_VELOCITY] = {128, 4, S},             \
    [DXL_ITEM_PRESENT_POSITION] = {132, 4, S},             \
    [DXL_ITEM_PRESENT_VOLTAGE] = {144, 2, U},              \
    [DXL_ITEM_PRESENT_TEMPERATURE] = {146, 1, U}

/* X-series Hardware Error Status(70), as Shutdown(63): bit 0 input voltage,
 * bit 2 overheating, bit 3 motor encoder, bit 4 electrical shock, bit 5 overload. */
#define X_COMMON_FIELDS                       \
    .position_min_ticks = 0,                  \
    .position_max_ticks = 4095,               \
    .position_center_ticks = 2048,            \
    .ticks_per_deg = 4096.0f / 360.0f,        \
    .velocity_rpm_per_lsb = 0.229f,           \
    .voltage_v_per_lsb = 0.1f,                \
    .return_delay_us_per_lsb = 2,             \
    .hw_input_voltage = 0x01u,                \
    .hw_overheating = 0x04u,                  \
    .hw_motor_encoder = 0x08u,                \
    .hw_electrical_shock = 0x10u,             \
    .hw_overload = 0x20u,                     \
    .n_baud_rates = 8,                        \
    .baud_rates_bps = {9600u, 57600u, 115200u, 1000000u, 2000000u, 3000000u, 4000000u, 4500000u}

const dxl_model_t dxl_model_xl430_w250 = {
    .model_number = DXL_MODEL_NUMBER_XL430_W250,
    .name = "XL430-W250",
    .items = {X_COMMON_ITEMS, [DXL_ITEM_PRESENT_LOAD] = {126, 2, S}},
    .load_percent_per_lsb = 0.1f,
    .current_ma_per_lsb = 0.0f,
    X_COMMON_FIELDS,
};

const dxl_model_t dxl_model_xm430_w350 = {
    .model_number = DXL_MODEL_NUMBER_XM430_W350,
    .name = "XM430-W350",
    .items = {X_COMMON_ITEMS, [DXL_ITEM_PRESENT_CURRENT] = {126, 2, S}},
    .load_percent_per_lsb = 0.0f,
    .current_ma_per_lsb = 2.69f,
    X_COMMON_FIELDS,
};

#undef U
#undef S
#undef B10

static const dxl_model_t *const models[] = {&dxl_model_xl320, &dxl_model_xl430_w250, &dxl_model_xm430_w350};

const dxl_model_t *dxl_model_find(uint16_t model_number)
{
    for (size_t i = 0; i < sizeof models / sizeof models[0]; i++) {
        if (models[i]->model_number == model_number) {
            return models[i];
        }
    }
    return NULL;
}

const dxl_item_t *dxl_model_item(const dxl_model_t *m, dxl_item_id_t item)
{
    if (m == NULL || (unsigned)item >= (unsigned)DXL_ITEM_COUNT || m->items[item].size == 0u) {
        return NULL;
    }
    return &m->items[item];
}

int32_t dxl_clamp_ticks(const dxl_model_t *m, int32_t ticks)
{
    if (m == NULL) {
        return ticks;
    }
    if (ticks < m->position_min_ticks) {
        return m->position_min_ticks;
    }
    if (ticks > m->position_max_ticks) {
        return m->position_max_ticks;
    }
    return ticks;
}

void dxl_degs_to_ticks(const dxl_model_t *m, const float *deg, int32_t *ticks, size_t n)
{
    if (m == NULL) {
        for (size_t i = 0; i < n; i++) {
            ticks[i] = 0;
        }
        return;
    }
    /* The model's constants once for the whole batch (the goals of every joint,
     * per tick); the clamps through ciqr_fcmp.h (no soft-float call on the M3). */
    const int32_t center = m->position_center_ticks, lo = m->position_min_ticks, hi = m->position_max_ticks;
    const float center_f = (float)center, lo_f = (float)lo, hi_f = (float)hi, per_deg = m->ticks_per_deg;
    for (size_t i = 0; i < n; i++) {
        const float d = deg[i];
        if (ciqr_f32_is_nan(d)) { /* NaN: hold the joint at its centre rather than at an end stop */
            ticks[i] = center;
            continue;
        }
        /* Clamp in float first, so +-inf and huge angles never reach the int conversion. */
        const float t = center_f + d * per_deg;
        if (ciqr_f32_le(t, lo_f)) {
            ticks[i] = lo;
        } else if (ciqr_f32_ge(t, hi_f)) {
            ticks[i] = hi;
        } else {
            /* min < t < max here, so the rounded value is inside the range already. */
            ticks[i] = ciqr_f32_ge(t, 0.0f) ? (int32_t)(t + 0.5f) : -(int32_t)(0.5f - t);
        }
    }
}

int32_t dxl_deg_to_ticks(const dxl_model_t *m, float deg)
{
    int32_t ticks;
    dxl_degs_to_ticks(m, &deg, &ticks, 1u);
    return ticks;
}

float dxl_ticks_to_deg(const dxl_model_t *m, int32_t ticks)
{
    if (m == NULL) {
        return 0.0f;
    }
    /* In float, so even INT32_MIN cannot overflow the subtraction. */
    return ((float)ticks - (float)m->position_center_ticks) / m->ticks_per_deg;
}

uint8_t dxl_hw_error_decode(const dxl_model_t *m, uint8_t raw)
{
    if (m == NULL) {
        return (raw != 0u) ? (uint8_t)DXL_HW_UNKNOWN : 0u;
    }
    const uint8_t masks[5] = {m->hw_input_voltage, m->hw_overheating, m->hw_motor_encoder, m->hw_electrical_shock,
                              m->hw_overload};
    const uint8_t flags[5] = {DXL_HW_INPUT_VOLTAGE, DXL_HW_OVERHEATING, DXL_HW_MOTOR_ENCODER,
                              DXL_HW_ELECTRICAL_SHOCK, DXL_HW_OVERLOAD};
    uint8_t out = 0;
    uint8_t known = 0;
    for (size_t i = 0; i < 5u; i++) {
        known |= masks[i];
        if (raw & masks[i]) {
            out |= flags[i];
        }
    }
    if (raw & (uint8_t)~known) {
        out |= (uint8_t)DXL_HW_UNKNOWN;
    }
    return out;
}

ciqr_err_t dxl_baud_to_value(const dxl_model_t *m, uint32_t baud_bps, uint8_t *value)
{
    if (m == NULL || value == NULL) {
        return CIQR_ERR_ARG;
    }
    for (uint8_t i = 0; i < m->n_baud_rates && i < 8u; i++) {
        if (m->baud_rates_bps[i] == baud_bps) {
            *value = i;
            return CIQR_OK;
        }
    }
    return CIQR_ERR_NOT_FOUND;
}

static bool size_ok(uint8_t size)
{
    return size == 1u || size == 2u || size == 4u;
}

int32_t dxl_item_decode(const dxl_item_t *item, const uint8_t *le)
{
    if (item == NULL || le == NULL || !size_ok(item->size)) {
        return 0;
    }
    uint32_t raw = 0;
    for (uint8_t i = item->size; i > 0u; i--) {
        raw = (raw << 8) | le[i - 1u];
    }
    switch (item->format) {
    case DXL_FORMAT_SIGNED: {
        if (item->size == 4u) {
            /* Two's complement without relying on an implementation-defined cast. */
            return (raw > 0x7FFFFFFFu) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
        }
        const uint32_t sign = 1u << (8u * item->size - 1u);
        return (raw & sign) ? (int32_t)raw - (int32_t)(sign << 1) : (int32_t)raw;
    }
    case DXL_FORMAT_SIGN_BIT10: {
        const int32_t magnitude = (int32_t)(raw & 0x3FFu);
        return (raw & 0x400u) ? -magnitude : magnitude;
    }
    case DXL_FORMAT_UNSIGNED:
    default:
        return (raw > 0x7FFFFFFFu) ? -(int32_t)(~raw) - 1 : (int32_t)raw;
    }
}

ciqr_err_t dxl_item_encode(const dxl_item_t *item, int32_t value, uint8_t *le)
{
    if (item == NULL || le == NULL || !size_ok(item->size)) {
        return CIQR_ERR_ARG;
    }
    const uint8_t size = item->size;
    uint32_t raw;
    switch (item->format) {
    case DXL_FORMAT_SIGNED:
        if (size < 4u) {
            const int32_t lim = (int32_t)(1u << (8u * size - 1u));
            if (value < -lim || value >= lim) {
                return CIQR_ERR_RANGE;
            }
        }
        raw = (uint32_t)value;
        break;
    case DXL_FORMAT_SIGN_BIT10:
        if (value < -1023 || value > 1023) {
            return CIQR_ERR_RANGE;
        }
        raw = (value < 0) ? (0x400u | (uint32_t)(-value)) : (uint32_t)value;
        break;
    case DXL_FORMAT_UNSIGNED:
    default:
        if (value < 0 || (size < 4u && (uint32_t)value >= (1u << (8u * size)))) {
            return CIQR_ERR_RANGE;
        }
        raw = (uint32_t)value;
        break;
    }
    for (uint8_t i = 0; i < size; i++) {
        le[i] = (uint8_t)(raw & 0xFFu);
        raw >>= 8;
    }
    return CIQR_OK;
}
