/*
 * The native twin of sim/xl320.py (Xl320Servo), sim/servo_bus.py (ServoBus),
 * the receiving half of sim/dxl_protocol.py (PacketParser, build_status) and
 * LockstepBusPort (sim/fil.py). See xl320_bank.h.
 *
 * It must stay bit-identical to the Python reference: every floating-point
 * expression below is the Python one in the same order (Python float = C
 * double, built with -ffp-contract=off), Python's round() is nearbyint() in
 * the default rounding mode, min()/max() keep Python's argument preference,
 * and the functions are laid out like the Python methods they mirror (the
 * names say which). Change one side, change the other; the differential
 * tests (tests/python/test_native_bus.py) fail otherwise.
 *
 * Independent of firmware/ on purpose: this is the servo side the firmware's
 * Dynamixel master is checked against.
 */
#include "xl320_bank.h"

#include <math.h>
#include <string.h>

/* --- Protocol 2.0 ------------------------------------------------------------ */
#define BROADCAST_ID 0xFEu
#define HEADER_LEN 7u /* FF FF FD 00 ID LEN_L LEN_H */

#define INST_PING 0x01u
#define INST_READ 0x02u
#define INST_WRITE 0x03u
#define INST_REG_WRITE 0x04u
#define INST_ACTION 0x05u
#define INST_FACTORY_RESET 0x06u
#define INST_REBOOT 0x08u
#define INST_STATUS 0x55u
#define INST_SYNC_READ 0x82u
#define INST_SYNC_WRITE 0x83u
#define INST_BULK_READ 0x92u
#define INST_BULK_WRITE 0x93u

#define ERR_NONE 0x00u
#define ERR_INSTRUCTION 0x02u
#define ERR_CRC 0x03u
#define ERR_DATA_RANGE 0x04u
#define ERR_DATA_LENGTH 0x05u
#define ERR_DATA_LIMIT 0x06u
#define ERR_ACCESS 0x07u
#define ERR_ALERT_BIT 0x80u

/* The receive buffer: a whole packet of the largest length plus one chunk
 * of fresh bytes (xlb_write feeds the parser in chunks; see parser_feed). */
#define RX_CAPACITY (2u * (HEADER_LEN + XLB_MAX_PACKET_LENGTH))
/* A status packet: header, instruction, error, up to a whole table of
 * parameters, stuffing (at most one byte per three), CRC. */
#define STATUS_MAX (HEADER_LEN + 2u + XLB_TABLE_SIZE + (XLB_TABLE_SIZE + 2u) / 3u + 2u)

/* --- the control table (xl320.CONTROL_TABLE) -------------------------------- */
#define A_MODEL_NUMBER 0u
#define A_FIRMWARE_VERSION 2u
#define A_ID 3u
#define A_BAUD 4u
#define A_RETURN_DELAY 5u
#define A_CW_LIMIT 6u
#define A_CCW_LIMIT 8u
#define A_CONTROL_MODE 11u
#define A_TEMPERATURE_LIMIT 12u
#define A_MIN_VOLTAGE 13u
#define A_MAX_VOLTAGE 14u
#define A_MAX_TORQUE 15u
#define A_STATUS_RETURN_LEVEL 17u
#define A_SHUTDOWN 18u
#define A_TORQUE_ENABLE 24u
#define A_GOAL 30u
#define A_MOVING_SPEED 32u
#define A_TORQUE_LIMIT 35u
#define A_PRESENT_POSITION 37u
#define A_PRESENT_SPEED 39u
#define A_PRESENT_LOAD 41u
#define A_PRESENT_VOLTAGE 45u
#define A_PRESENT_TEMPERATURE 46u
#define A_REGISTERED 47u
#define A_MOVING 49u
#define A_HW_ERROR 50u

#define NO_INITIAL (-1) /* set at power-on from the motor */

typedef struct {
    uint8_t address;
    uint8_t size;
    bool writable;
    bool eeprom;
    int32_t initial;
    int32_t minimum;
    int32_t maximum;
} item_t;

/* Address, size, access, initial value and range exactly as xl320.py lists them. */
static const item_t ITEMS[] = {
    {0, 2, false, true, 350, 0, 0},       /* model_number */
    {2, 1, false, true, NO_INITIAL, 0, 0}, /* firmware_version */
    {3, 1, true, true, 1, 0, 252},        /* id */
    {4, 1, true, true, 3, 0, 3},          /* baud_rate */
    {5, 1, true, true, 250, 0, 254},      /* return_delay_time */
    {6, 2, true, true, 0, 0, 1023},       /* cw_angle_limit */
    {8, 2, true, true, 1023, 0, 1023},    /* ccw_angle_limit */
    {11, 1, true, true, 2, 1, 2},         /* control_mode */
    {12, 1, true, true, 65, 0, 150},      /* temperature_limit */
    {13, 1, true, true, 60, 50, 250},     /* min_voltage_limit */
    {14, 1, true, true, 90, 50, 250},     /* max_voltage_limit */
    {15, 2, true, true, 1023, 0, 1023},   /* max_torque */
    {17, 1, true, true, 2, 0, 2},         /* status_return_level */
    {18, 1, true, true, 3, 0, 7},         /* shutdown */
    {24, 1, true, false, 0, 0, 1},        /* torque_enable */
    {25, 1, true, false, 0, 0, 7},        /* led */
    {27, 1, true, false, 0, 0, 254},      /* d_gain */
    {28, 1, true, false, 0, 0, 254},      /* i_gain */
    {29, 1, true, false, 32, 0, 254},     /* p_gain */
    {30, 2, true, false, NO_INITIAL, 0, 1023}, /* goal_position */
    {32, 2, true, false, 0, 0, 2047},     /* moving_speed */
    {35, 2, true, false, NO_INITIAL, 0, 1023}, /* torque_limit */
    {37, 2, false, false, 0, 0, 0},       /* present_position */
    {39, 2, false, false, 0, 0, 0},       /* present_speed */
    {41, 2, false, false, 0, 0, 0},       /* present_load */
    {45, 1, false, false, 0, 0, 0},       /* present_voltage */
    {46, 1, false, false, 0, 0, 0},       /* present_temperature */
    {47, 1, false, false, 0, 0, 0},       /* registered */
    {49, 1, false, false, 0, 0, 0},       /* moving */
    {50, 1, false, false, 0, 0, 0},       /* hardware_error_status */
    {51, 2, true, false, 32, 0, 1023},    /* punch */
};
#define N_ITEMS (sizeof ITEMS / sizeof ITEMS[0])

#define HW_OVERHEATING 0x02u
#define HW_INPUT_VOLTAGE 0x04u
#define DIRECTION_BIT 0x400u

/* The module constants of xl320.py, as Python computes them. */
#define PI 3.141592653589793
static const double SPEED_UNIT_RPM = 0.111;
static const double LOAD_UNIT = 0.001;
static const double RPM_TO_RAD_S = 2.0 * PI / 60.0;
static const double DEG_TO_RAD = PI / 180.0; /* math.radians(x) is x * degToRad */
static const double RAD_TO_DEG = 180.0 / PI; /* math.degrees(x) is x * radToDeg */

/* --- state ------------------------------------------------------------------ */
typedef enum { JOINT_EXTERNAL, JOINT_FIRST_ORDER } joint_kind_t;

typedef struct {
    uint8_t mem[XLB_TABLE_SIZE];
    xlb_faults_t faults;
    xlb_model_t model;
    joint_kind_t kind;
    /* The joint: sensed (external) or integrated (first order) state. */
    double position_rad;
    double velocity_rad_s;
    double effort_nm;
    /* FirstOrderJoint */
    double time_constant_s;
    double stiffness;
    bool fo_has_setpoint;
    double fo_setpoint_rad;
    double fo_max_torque_nm;
    /* PyBulletJoint: its slot and its latest command not yet taken */
    uint32_t slot;
    double friction_nm;
    double kp;
    double kd;
    bool command_pending;
    int command_mode;
    double command_target_rad;
    double command_velocity_rad_s;
    double command_force_nm;
    /* Xl320Servo */
    double setpoint_rad;
    bool has_registered;
    uint16_t registered_address;
    uint8_t registered_len;
    uint8_t registered_data[XLB_TABLE_SIZE];
} servo_t;

typedef struct {
    double start_s;
    uint32_t offset;
    uint32_t length;
} reply_t;

struct xlb_bank {
    uint32_t n_servos;
    uint32_t n_external;
    uint32_t master_baud_bps;
    double wire_free_s;
    servo_t servos[XLB_MAX_SERVOS];
    uint32_t external[XLB_MAX_SERVOS]; /* slot -> servo index */
    /* PacketParser */
    size_t rx_len;
    uint8_t rx[RX_CAPACITY];
    /* status packets on their way to the master, oldest first */
    uint32_t reply_head;
    uint32_t reply_count;
    uint32_t delivered; /* bytes of the oldest already handed out */
    uint32_t reply_end; /* end of the queued bytes in reply_bytes */
    uint32_t replies_dropped;
    reply_t replies[XLB_MAX_REPLIES];
    uint8_t reply_bytes[XLB_REPLY_CAPACITY];
};

struct xlb_port {
    xlb_bank_t *bank;
    double origin_s; /* bus time of firmware time 0 */
    double wire_free_s;
    double last_s;   /* arrival of the last byte taken, or end of the write */
    size_t taken;    /* bytes taken of the status packet being received */
    size_t total;    /* its length, 0 until its header is in */
    size_t head_len; /* its first bytes, up to the length field */
    uint8_t head[HEADER_LEN];
    xlb_port_stats_t stats;
    size_t fifo_start; /* received, not yet taken by the master */
    size_t fifo_len;
    uint8_t fifo[XLB_REPLY_CAPACITY];
};

/* --- Python's helpers ------------------------------------------------------- */
/* max(a, b) and min(a, b) return a unless b is strictly better (NaN included). */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* min(hi, round(x)) for x >= 0 (round half even). */
static uint32_t rounded_capped(double x, uint32_t hi)
{
    double r = nearbyint(x);
    if (!(r < (double)hi)) {
        return r >= (double)hi ? hi : 0u; /* NaN: Python would raise; 0 here */
    }
    return r > 0.0 ? (uint32_t)r : 0u;
}

static uint32_t baud_of_code(uint8_t code)
{
    static const uint32_t bps[4] = {9600u, 57600u, 115200u, 1000000u};
    return code < 4u ? bps[code] : 0u;
}

static uint32_t u16_at(const uint8_t *p) { return (uint32_t)p[0] | ((uint32_t)p[1] << 8); }

static const item_t *item_at(uint32_t address)
{
    for (size_t k = 0; k < N_ITEMS; k++) {
        if (address >= ITEMS[k].address && address < (uint32_t)ITEMS[k].address + ITEMS[k].size) {
            return &ITEMS[k];
        }
    }
    return NULL;
}

static void set_item(servo_t *s, const item_t *item, uint32_t value)
{
    s->mem[item->address] = (uint8_t)(value & 0xFFu);
    if (item->size == 2u) {
        s->mem[item->address + 1u] = (uint8_t)(value >> 8);
    }
}

static void set_u16(servo_t *s, uint32_t address, uint32_t value)
{
    s->mem[address] = (uint8_t)(value & 0xFFu);
    s->mem[address + 1u] = (uint8_t)((value >> 8) & 0xFFu);
}

/* --- the joint backends (joint_backend.py, world.PyBulletJoint) ------------- */
static void joint_relax(servo_t *s)
{
    if (s->kind == JOINT_FIRST_ORDER) {
        s->fo_has_setpoint = false;
        return;
    }
    s->command_pending = true;
    s->command_mode = XLB_MODE_VELOCITY;
    s->command_target_rad = 0.0;
    s->command_velocity_rad_s = 0.0;
    s->command_force_nm = s->friction_nm;
}

static void joint_command(servo_t *s, double setpoint_rad, double velocity_rad_s, double max_torque_nm)
{
    if (s->kind == JOINT_FIRST_ORDER) {
        s->fo_has_setpoint = true;
        s->fo_setpoint_rad = setpoint_rad;
        s->fo_max_torque_nm = max_torque_nm;
        return;
    }
    s->command_pending = true;
    s->command_mode = XLB_MODE_POSITION;
    s->command_target_rad = setpoint_rad;
    s->command_velocity_rad_s = velocity_rad_s;
    s->command_force_nm = max_torque_nm;
}

/* FirstOrderJoint.advance; an external joint moves when the host steps its physics. */
static void joint_advance(servo_t *s, double dt_s)
{
    if (s->kind != JOINT_FIRST_ORDER) {
        return;
    }
    if (!s->fo_has_setpoint || s->fo_max_torque_nm <= 0.0) {
        s->velocity_rad_s = 0.0;
        s->effort_nm = 0.0;
        return;
    }
    double error = s->fo_setpoint_rad - s->position_rad;
    s->effort_nm = py_max(-s->fo_max_torque_nm, py_min(s->fo_max_torque_nm, s->stiffness * error));
    double step = error * (1.0 - exp(-dt_s / s->time_constant_s));
    s->position_rad += step;
    s->velocity_rad_s = dt_s > 0.0 ? step / dt_s : 0.0;
}

/* --- Xl320Servo ------------------------------------------------------------- */
/* Xl320Model.rad_to_ticks */
static uint32_t rad_to_ticks(const xlb_model_t *model, double angle_rad)
{
    if (isnan(angle_rad)) {
        return (uint32_t)model->center_tick;
    }
    double ticks = nearbyint((double)model->center_tick + angle_rad * RAD_TO_DEG / model->deg_per_tick);
    if (ticks < 0.0) {
        return 0u;
    }
    return ticks > 1023.0 ? 1023u : (uint32_t)ticks;
}

/* _flush_sense (done at once: the table is then up to date whenever read). */
static void sense(servo_t *s)
{
    const xlb_model_t *model = &s->model;
    uint32_t position = rad_to_ticks(model, s->position_rad);
    set_u16(s, A_PRESENT_POSITION, position);
    double velocity = s->velocity_rad_s;
    uint32_t speed = rounded_capped(fabs(velocity) / RPM_TO_RAD_S / SPEED_UNIT_RPM, 1023u);
    speed |= (velocity < 0.0 && speed) ? DIRECTION_BIT : 0u;
    set_u16(s, A_PRESENT_SPEED, speed);
    double effort = s->effort_nm;
    uint32_t load = rounded_capped(fabs(effort) / model->stall_torque_nm / LOAD_UNIT, 1023u);
    load |= (effort < 0.0 && load) ? DIRECTION_BIT : 0u;
    set_u16(s, A_PRESENT_LOAD, load);
}

static void load_eeprom_defaults(servo_t *s, bool keep_id, bool keep_baud)
{
    for (size_t k = 0; k < N_ITEMS; k++) {
        const item_t *item = &ITEMS[k];
        if (!item->eeprom || (keep_id && item->address == A_ID) || (keep_baud && item->address == A_BAUD)) {
            continue;
        }
        set_item(s, item, item->initial != NO_INITIAL ? (uint32_t)item->initial : 0u);
    }
    s->mem[A_FIRMWARE_VERSION] = (uint8_t)s->model.firmware_version;
}

static void power_on(servo_t *s)
{
    for (size_t k = 0; k < N_ITEMS; k++) {
        const item_t *item = &ITEMS[k];
        if (!item->eeprom) {
            set_item(s, item, item->initial != NO_INITIAL ? (uint32_t)item->initial : 0u);
        }
    }
    set_u16(s, A_TORQUE_LIMIT, u16_at(&s->mem[A_MAX_TORQUE]));
    s->has_registered = false;
    sense(s);
    s->mem[A_PRESENT_VOLTAGE] = (uint8_t)s->model.voltage_code;
    s->mem[A_PRESENT_TEMPERATURE] = (uint8_t)s->model.temperature_code;
    set_u16(s, A_GOAL, u16_at(&s->mem[A_PRESENT_POSITION]));
    s->setpoint_rad = s->position_rad;
    joint_relax(s);
}

static uint32_t servo_baud_bps(const servo_t *s) { return baud_of_code(s->mem[A_BAUD]); }

static bool answers(const servo_t *s, uint32_t instruction)
{
    if (s->faults.no_reply) {
        return false;
    }
    uint8_t level = s->mem[A_STATUS_RETURN_LEVEL];
    if (instruction == INST_PING) {
        return true;
    }
    if (instruction == INST_READ) {
        return level >= 1u;
    }
    return level >= 2u;
}

static uint8_t error_byte(const servo_t *s, uint32_t error_number)
{
    return (uint8_t)(error_number | (s->mem[A_HW_ERROR] ? ERR_ALERT_BIT : 0u));
}

/* Xl320Servo.read: the error number; the data stays in the table. */
static uint32_t servo_read(uint32_t address, uint32_t length)
{
    if (length < 1u || address + length > XLB_TABLE_SIZE) {
        return ERR_ACCESS;
    }
    return ERR_NONE;
}

static uint32_t check_write(const servo_t *s, uint32_t address, const uint8_t *data, size_t n)
{
    if (!n || address + n > XLB_TABLE_SIZE) {
        return ERR_ACCESS;
    }
    uint32_t end = address + (uint32_t)n;
    const uint8_t *m = s->mem;
    bool torque_on = m[A_TORQUE_ENABLE] == 1u;
    int32_t goal = -1, cw = -1, ccw = -1;
    uint32_t i = address;
    while (i < end) {
        const item_t *item = item_at(i);
        if (item == NULL || !item->writable) {
            return ERR_ACCESS;
        }
        if (i != item->address || i + item->size > end) {
            return ERR_DATA_LENGTH;
        }
        if (item->eeprom && torque_on) {
            return ERR_ACCESS;
        }
        uint32_t k = i - address;
        int32_t value = item->size == 1u ? (int32_t)data[k] : (int32_t)u16_at(&data[k]);
        if (!(item->minimum <= value && value <= item->maximum)) {
            return ERR_DATA_RANGE;
        }
        if (i == A_GOAL) {
            goal = value;
        } else if (i == A_CW_LIMIT) {
            cw = value;
        } else if (i == A_CCW_LIMIT) {
            ccw = value;
        }
        i += item->size;
    }
    if (goal >= 0 && m[A_CONTROL_MODE] == 2u) {
        if (cw < 0) {
            cw = (int32_t)u16_at(&m[A_CW_LIMIT]);
        }
        if (ccw < 0) {
            ccw = (int32_t)u16_at(&m[A_CCW_LIMIT]);
        }
        if (!(cw <= goal && goal <= ccw)) {
            return ERR_DATA_LIMIT;
        }
    }
    return ERR_NONE;
}

static uint32_t servo_write(servo_t *s, uint32_t address, const uint8_t *data, size_t n)
{
    uint32_t error = check_write(s, address, data, n);
    if (error != ERR_NONE) {
        return error;
    }
    bool was_enabled = s->mem[A_TORQUE_ENABLE] == 1u;
    memcpy(&s->mem[address], data, n);
    if (!was_enabled && s->mem[A_TORQUE_ENABLE] == 1u) {
        s->setpoint_rad = s->position_rad; /* torque on holds where the joint is */
    }
    return ERR_NONE;
}

static uint32_t reg_write(servo_t *s, uint32_t address, const uint8_t *data, size_t n)
{
    uint32_t error = check_write(s, address, data, n);
    if (error == ERR_NONE) { /* check_write bounds n by the table */
        s->has_registered = true;
        s->registered_address = (uint16_t)address;
        s->registered_len = (uint8_t)n;
        memcpy(s->registered_data, data, n);
        s->mem[A_REGISTERED] = 1u;
    }
    return error;
}

static uint32_t action(servo_t *s)
{
    if (!s->has_registered) {
        return ERR_INSTRUCTION;
    }
    s->has_registered = false;
    s->mem[A_REGISTERED] = 0u;
    uint8_t data[XLB_TABLE_SIZE];
    memcpy(data, s->registered_data, s->registered_len);
    return servo_write(s, s->registered_address, data, s->registered_len);
}

static bool factory_reset_option(uint32_t option) { return option == 0xFFu || option == 0x01u || option == 0x02u; }

static uint32_t factory_reset(servo_t *s, uint32_t option)
{
    if (!factory_reset_option(option)) {
        return ERR_DATA_RANGE;
    }
    load_eeprom_defaults(s, option == 0x01u || option == 0x02u, option == 0x02u);
    power_on(s);
    return ERR_NONE;
}

/* Xl320Servo.update */
static void servo_update(servo_t *s, double dt_s)
{
    uint8_t *m = s->mem;
    const xlb_model_t *model = &s->model;
    double position = s->position_rad, velocity = s->velocity_rad_s;
    sense(s);
    int32_t voltage = model->voltage_code, temperature = model->temperature_code;
    double max_speed = model->no_load_speed_rad_s;
    m[A_PRESENT_VOLTAGE] = (uint8_t)voltage;
    m[A_PRESENT_TEMPERATURE] = (uint8_t)temperature;
    /* _check_hardware_errors */
    uint32_t detected = (uint32_t)s->faults.hardware_error_bits & 0x07u;
    if (!(m[A_MIN_VOLTAGE] <= voltage && voltage <= m[A_MAX_VOLTAGE])) {
        detected |= HW_INPUT_VOLTAGE;
    }
    if (temperature > m[A_TEMPERATURE_LIMIT]) {
        detected |= HW_OVERHEATING;
    }
    if (detected) {
        m[A_HW_ERROR] = (uint8_t)(m[A_HW_ERROR] | detected);
        if (detected & m[A_SHUTDOWN]) {
            m[A_TORQUE_LIMIT] = m[A_TORQUE_LIMIT + 1u] = 0u;
        }
    }
    /* _drive */
    uint32_t torque_limit = u16_at(&m[A_TORQUE_LIMIT]);
    if (m[A_TORQUE_ENABLE] != 1u || torque_limit == 0u) {
        joint_relax(s);
        s->setpoint_rad = position;
        m[A_MOVING] = fabs(velocity) > 0.2 ? 1u : 0u;
        joint_advance(s, dt_s);
        return;
    }
    double velocity_rad_s = 0.0;
    bool ramping = false;
    if (s->faults.stuck) {
        /* the setpoint stays where the joint jammed */
    } else if (m[A_CONTROL_MODE] == 1u) { /* wheel mode: Moving Speed is a signed output */
        uint32_t raw = u16_at(&m[A_MOVING_SPEED]);
        double fraction = (double)(raw & 0x3FFu) / 1023.0;
        velocity_rad_s = fraction * max_speed * ((raw & DIRECTION_BIT) ? -1.0 : 1.0);
        s->setpoint_rad = position + velocity_rad_s * dt_s;
        ramping = velocity_rad_s != 0.0;
    } else {
        double goal_rad =
            (double)((int32_t)u16_at(&m[A_GOAL]) - model->center_tick) * model->deg_per_tick * DEG_TO_RAD;
        uint32_t raw = u16_at(&m[A_MOVING_SPEED]) & 0x3FFu;
        double speed = raw == 0u ? max_speed : py_min(max_speed, (double)raw * SPEED_UNIT_RPM * RPM_TO_RAD_S);
        double error = goal_rad - s->setpoint_rad;
        double step = speed * dt_s;
        if (fabs(error) <= step) {
            s->setpoint_rad = goal_rad;
        } else {
            s->setpoint_rad += copysign(step, error);
            velocity_rad_s = copysign(speed, error);
            ramping = true;
        }
    }
    uint32_t max_torque = u16_at(&m[A_MAX_TORQUE]);
    uint32_t limit = max_torque < torque_limit ? max_torque : torque_limit;
    double cap = (double)limit * LOAD_UNIT * model->stall_torque_nm;
    /* A DC motor's torque falls linearly to zero at the no-load speed. */
    double derate = py_max(model->min_torque_fraction, 1.0 - fabs(velocity) / max_speed);
    joint_command(s, s->setpoint_rad, velocity_rad_s, cap * derate);
    m[A_MOVING] = (ramping || fabs(velocity) > 0.2) ? 1u : 0u;
    joint_advance(s, dt_s);
}

/* --- dxl_protocol: CRC, status packets ------------------------------------- */
static uint16_t crc16(const uint8_t *data, size_t n, uint16_t crc)
{
    static const uint16_t table[256] = {
        0x0000, 0x8005, 0x800F, 0x000A, 0x801B, 0x001E, 0x0014, 0x8011, 0x8033, 0x0036, 0x003C, 0x8039,
        0x0028, 0x802D, 0x8027, 0x0022, 0x8063, 0x0066, 0x006C, 0x8069, 0x0078, 0x807D, 0x8077, 0x0072,
        0x0050, 0x8055, 0x805F, 0x005A, 0x804B, 0x004E, 0x0044, 0x8041, 0x80C3, 0x00C6, 0x00CC, 0x80C9,
        0x00D8, 0x80DD, 0x80D7, 0x00D2, 0x00F0, 0x80F5, 0x80FF, 0x00FA, 0x80EB, 0x00EE, 0x00E4, 0x80E1,
        0x00A0, 0x80A5, 0x80AF, 0x00AA, 0x80BB, 0x00BE, 0x00B4, 0x80B1, 0x8093, 0x0096, 0x009C, 0x8099,
        0x0088, 0x808D, 0x8087, 0x0082, 0x8183, 0x0186, 0x018C, 0x8189, 0x0198, 0x819D, 0x8197, 0x0192,
        0x01B0, 0x81B5, 0x81BF, 0x01BA, 0x81AB, 0x01AE, 0x01A4, 0x81A1, 0x01E0, 0x81E5, 0x81EF, 0x01EA,
        0x81FB, 0x01FE, 0x01F4, 0x81F1, 0x81D3, 0x01D6, 0x01DC, 0x81D9, 0x01C8, 0x81CD, 0x81C7, 0x01C2,
        0x0140, 0x8145, 0x814F, 0x014A, 0x815B, 0x015E, 0x0154, 0x8151, 0x8173, 0x0176, 0x017C, 0x8179,
        0x0168, 0x816D, 0x8167, 0x0162, 0x8123, 0x0126, 0x012C, 0x8129, 0x0138, 0x813D, 0x8137, 0x0132,
        0x0110, 0x8115, 0x811F, 0x011A, 0x810B, 0x010E, 0x0104, 0x8101, 0x8303, 0x0306, 0x030C, 0x8309,
        0x0318, 0x831D, 0x8317, 0x0312, 0x0330, 0x8335, 0x833F, 0x033A, 0x832B, 0x032E, 0x0324, 0x8321,
        0x0360, 0x8365, 0x836F, 0x036A, 0x837B, 0x037E, 0x0374, 0x8371, 0x8353, 0x0356, 0x035C, 0x8359,
        0x0348, 0x834D, 0x8347, 0x0342, 0x03C0, 0x83C5, 0x83CF, 0x03CA, 0x83DB, 0x03DE, 0x03D4, 0x83D1,
        0x83F3, 0x03F6, 0x03FC, 0x83F9, 0x03E8, 0x83ED, 0x83E7, 0x03E2, 0x83A3, 0x03A6, 0x03AC, 0x83A9,
        0x03B8, 0x83BD, 0x83B7, 0x03B2, 0x0390, 0x8395, 0x839F, 0x039A, 0x838B, 0x038E, 0x0384, 0x8381,
        0x0280, 0x8285, 0x828F, 0x028A, 0x829B, 0x029E, 0x0294, 0x8291, 0x82B3, 0x02B6, 0x02BC, 0x82B9,
        0x02A8, 0x82AD, 0x82A7, 0x02A2, 0x82E3, 0x02E6, 0x02EC, 0x82E9, 0x02F8, 0x82FD, 0x82F7, 0x02F2,
        0x02D0, 0x82D5, 0x82DF, 0x02DA, 0x82CB, 0x02CE, 0x02C4, 0x82C1, 0x8243, 0x0246, 0x024C, 0x8249,
        0x0258, 0x825D, 0x8257, 0x0252, 0x0270, 0x8275, 0x827F, 0x027A, 0x826B, 0x026E, 0x0264, 0x8261,
        0x0220, 0x8225, 0x822F, 0x022A, 0x823B, 0x023E, 0x0234, 0x8231, 0x8213, 0x0216, 0x021C, 0x8219,
        0x0208, 0x820D, 0x8207, 0x0202,
    };
    for (size_t i = 0; i < n; i++) {
        crc = (uint16_t)(((crc & 0xFFu) << 8) ^ table[((crc >> 8) ^ data[i]) & 0xFFu]);
    }
    return crc;
}

static bool is_pattern(const uint8_t *p) { return p[0] == 0xFFu && p[1] == 0xFFu && p[2] == 0xFDu; }

/* dxl_protocol.build_status: the stuffed packet into out (STATUS_MAX bytes); its length. */
static size_t build_status(uint8_t *out, uint8_t servo_id, uint8_t error, const uint8_t *params, size_t n)
{
    uint8_t body[2u + XLB_TABLE_SIZE];
    body[0] = INST_STATUS;
    body[1] = error;
    if (n) {
        memcpy(&body[2], params, n);
    }
    size_t body_len = n + 2u;
    size_t k = HEADER_LEN;
    for (size_t i = 0; i < body_len;) {
        if (i + 3u <= body_len && is_pattern(&body[i])) { /* stuff(): one non-overlapping replace */
            out[k++] = 0xFFu;
            out[k++] = 0xFFu;
            out[k++] = 0xFDu;
            out[k++] = 0xFDu;
            i += 3u;
        } else {
            out[k++] = body[i++];
        }
    }
    size_t length = k - HEADER_LEN + 2u;
    out[0] = 0xFFu;
    out[1] = 0xFFu;
    out[2] = 0xFDu;
    out[3] = 0x00u;
    out[4] = servo_id;
    out[5] = (uint8_t)(length & 0xFFu);
    out[6] = (uint8_t)(length >> 8);
    uint16_t crc = crc16(out, k, 0u);
    out[k++] = (uint8_t)(crc & 0xFFu);
    out[k++] = (uint8_t)(crc >> 8);
    return k;
}

/* --- the reply queue -------------------------------------------------------- */
static double byte_time_s(const xlb_bank_t *b) { return 10.0 / (double)b->master_baud_bps; }

static void queue_reply(xlb_bank_t *b, double start_s, const uint8_t *data, size_t n)
{
    if (b->reply_count == XLB_MAX_REPLIES) {
        b->replies_dropped++;
        return;
    }
    if (b->reply_end + n > XLB_REPLY_CAPACITY && b->reply_count) { /* move the queued bytes to the front */
        uint32_t first = b->replies[b->reply_head].offset;
        memmove(b->reply_bytes, &b->reply_bytes[first], b->reply_end - first);
        for (uint32_t k = 0; k < b->reply_count; k++) {
            b->replies[(b->reply_head + k) % XLB_MAX_REPLIES].offset -= first;
        }
        b->reply_end -= first;
    }
    if (b->reply_end + n > XLB_REPLY_CAPACITY) {
        b->replies_dropped++;
        return;
    }
    reply_t *r = &b->replies[(b->reply_head + b->reply_count) % XLB_MAX_REPLIES];
    r->start_s = start_s;
    r->offset = b->reply_end;
    r->length = (uint32_t)n;
    memcpy(&b->reply_bytes[b->reply_end], data, n);
    b->reply_end += (uint32_t)n;
    b->reply_count++;
}

static void pop_reply(xlb_bank_t *b)
{
    b->reply_head = (b->reply_head + 1u) % XLB_MAX_REPLIES;
    b->reply_count--;
    b->delivered = 0u;
    if (b->reply_count == 0u) {
        b->reply_head = 0u;
        b->reply_end = 0u;
    }
}

/* ServoBus.read; the first `first_cap` bytes also go to `first` (may be NULL). */
static size_t bus_read(xlb_bank_t *b, bool all, double now_s, uint8_t *dst, size_t cap, uint8_t *first,
                       size_t first_cap)
{
    double byte_s = byte_time_s(b);
    size_t produced = 0;
    while (b->reply_count) {
        const reply_t *r = &b->replies[b->reply_head];
        uint32_t available = r->length;
        if (!all) {
            /* max(0, min(len, int((now_s - start_s) / byte_time_s + 1e-9))) */
            double x = (now_s - r->start_s) / byte_s + 1e-9;
            available = !(x > 0.0) ? 0u : (x >= (double)r->length ? r->length : (uint32_t)x);
        }
        if (available > b->delivered) {
            const uint8_t *src = &b->reply_bytes[r->offset + b->delivered];
            size_t n = available - b->delivered;
            for (size_t k = 0; k < n; k++, produced++) {
                if (produced < cap) {
                    dst[produced] = src[k];
                }
                if (produced < first_cap) {
                    first[produced] = src[k];
                }
            }
            b->delivered = available;
        }
        if (b->delivered < r->length) {
            break;
        }
        pop_reply(b);
    }
    return produced;
}

/* ServoBus._reply: queue a status after the servo's return delay; when it ends. */
static double reply(xlb_bank_t *b, const servo_t *s, uint32_t error_number, const uint8_t *params, size_t n,
                    double after_s)
{
    uint8_t data[STATUS_MAX];
    size_t len = build_status(data, s->mem[A_ID], error_byte(s, error_number), params, n);
    double start_s = after_s + (double)s->mem[A_RETURN_DELAY] * 2e-6;
    queue_reply(b, start_s, data, len);
    return start_s + (double)len * (10.0 / (double)b->master_baud_bps);
}

/* --- ServoBus: dispatching -------------------------------------------------- */
typedef struct {
    uint8_t packet_id;
    uint8_t instruction;
    bool crc_ok;
    const uint8_t *params;
    size_t n_params;
} packet_t;

/* Servos that understand the master (same baud), all or one ID, in bus order. */
static size_t listening(const xlb_bank_t *b, bool any_id, uint32_t servo_id, uint8_t *out)
{
    size_t n = 0;
    for (uint32_t i = 0; i < b->n_servos; i++) {
        const servo_t *s = &b->servos[i];
        if (servo_baud_bps(s) == b->master_baud_bps && (any_id || s->mem[A_ID] == servo_id)) {
            out[n++] = (uint8_t)i;
        }
    }
    return n;
}

/* The first listening servo with that ID (ServoBus._by_id()[id][0]), or NULL. */
static servo_t *first_with_id(xlb_bank_t *b, uint32_t servo_id)
{
    uint8_t idx[XLB_MAX_SERVOS];
    return listening(b, false, servo_id, idx) ? &b->servos[idx[0]] : NULL;
}

/* Every listening servo with that ID, looked up now: the Python bus rebuilds
 * its ID index after each write that may change IDs or baud rates, and no
 * other write can change them, so a lookup now sees what it would. */
static void write_to_id(xlb_bank_t *b, uint32_t servo_id, uint32_t address, const uint8_t *data, size_t n)
{
    uint8_t idx[XLB_MAX_SERVOS];
    size_t count = listening(b, false, servo_id, idx);
    for (size_t k = 0; k < count; k++) {
        servo_write(&b->servos[idx[k]], address, data, n);
    }
}

enum { AFTER_NONE, AFTER_REBOOT, AFTER_FACTORY_RESET };

/* ServoBus._execute: the error number; status params into params/n_out. */
static uint32_t execute(servo_t *s, const packet_t *pk, uint8_t *params, size_t *n_out, int *after)
{
    const uint8_t *p = pk->params;
    size_t n = pk->n_params;
    *n_out = 0;
    *after = AFTER_NONE;
    switch (pk->instruction) {
    case INST_PING:
        memcpy(params, s->mem, 3u);
        *n_out = 3u;
        return ERR_NONE;
    case INST_READ: {
        if (n != 4u) {
            return ERR_DATA_LENGTH;
        }
        uint32_t address = u16_at(p), length = u16_at(p + 2);
        uint32_t error = servo_read(address, length);
        if (error == ERR_NONE) {
            memcpy(params, &s->mem[address], length);
            *n_out = length;
        }
        return error;
    }
    case INST_WRITE:
    case INST_REG_WRITE:
        if (n < 3u) {
            return ERR_DATA_LENGTH;
        }
        return pk->instruction == INST_WRITE ? servo_write(s, u16_at(p), p + 2, n - 2u)
                                             : reg_write(s, u16_at(p), p + 2, n - 2u);
    case INST_ACTION:
        return action(s);
    case INST_REBOOT:
        *after = AFTER_REBOOT; /* answers first, then reboots */
        return ERR_NONE;
    case INST_FACTORY_RESET:
        if (n != 1u || !factory_reset_option(p[0])) {
            return ERR_DATA_RANGE;
        }
        *after = AFTER_FACTORY_RESET;
        return ERR_NONE;
    default:
        /* Sync/Bulk need the broadcast ID; the XL-320 has no Clear, Fast Sync/Bulk Read. */
        return ERR_INSTRUCTION;
    }
}

/* ServoBus._chain_reads: one request; false when the chain breaks. */
static bool chain_read(xlb_bank_t *b, uint32_t servo_id, uint32_t address, uint32_t length, double *at_s)
{
    servo_t *s = first_with_id(b, servo_id);
    if (s == NULL || !answers(s, INST_READ)) {
        return false;
    }
    uint32_t error = servo_read(address, length);
    *at_s = reply(b, s, error, error == ERR_NONE ? &s->mem[address] : NULL, error == ERR_NONE ? length : 0u,
                  *at_s);
    return true;
}

static void handle_broadcast(xlb_bank_t *b, const packet_t *pk, double end_s)
{
    const uint8_t *p = pk->params;
    size_t n = pk->n_params;
    uint32_t inst = pk->instruction;
    uint8_t idx[XLB_MAX_SERVOS];
    size_t count = listening(b, true, 0u, idx);
    if (inst == INST_PING) {
        /* sorted(listening, key=servo_id): stable, ties in bus order */
        for (size_t i = 1; i < count; i++) {
            uint8_t v = idx[i];
            size_t j = i;
            while (j > 0 && b->servos[idx[j - 1u]].mem[A_ID] > b->servos[v].mem[A_ID]) {
                idx[j] = idx[j - 1u];
                j--;
            }
            idx[j] = v;
        }
        double at_s = end_s;
        for (size_t k = 0; k < count; k++) {
            servo_t *s = &b->servos[idx[k]];
            if (answers(s, inst)) {
                at_s = reply(b, s, ERR_NONE, s->mem, 3u, at_s);
            }
        }
    } else if ((inst == INST_WRITE || inst == INST_REG_WRITE) && n >= 3u) {
        for (size_t k = 0; k < count; k++) {
            servo_t *s = &b->servos[idx[k]];
            if (inst == INST_WRITE) {
                servo_write(s, u16_at(p), p + 2, n - 2u);
            } else {
                reg_write(s, u16_at(p), p + 2, n - 2u);
            }
        }
    } else if (inst == INST_ACTION) {
        for (size_t k = 0; k < count; k++) {
            action(&b->servos[idx[k]]);
        }
    } else if (inst == INST_REBOOT) {
        for (size_t k = 0; k < count; k++) {
            power_on(&b->servos[idx[k]]);
        }
    } else if (inst == INST_FACTORY_RESET && n == 1u && (p[0] == 0x01u || p[0] == 0x02u)) {
        /* a broadcast "reset all" (0xFF) is refused: it would give every servo ID 1 */
        for (size_t k = 0; k < count; k++) {
            factory_reset(&b->servos[idx[k]], p[0]);
        }
    } else if (inst == INST_SYNC_WRITE && n >= 4u) {
        uint32_t address = u16_at(p), length = u16_at(p + 2);
        const uint8_t *data = p + 4;
        size_t n_data = n - 4u, step = 1u + (size_t)length;
        for (size_t i = 0; i + step <= n_data; i += step) { /* stops at a truncated group */
            write_to_id(b, data[i], address, &data[i + 1u], length);
        }
    } else if (inst == INST_BULK_WRITE) {
        size_t i = 0;
        while (i + 5u <= n) {
            uint32_t servo_id = p[i], address = u16_at(&p[i + 1u]), length = u16_at(&p[i + 3u]);
            if (n - (i + 5u) < length) {
                break;
            }
            write_to_id(b, servo_id, address, &p[i + 5u], length);
            i += 5u + length;
        }
    } else if (inst == INST_SYNC_READ && n >= 5u) {
        uint32_t address = u16_at(p), length = u16_at(p + 2);
        double at_s = end_s;
        for (size_t i = 4u; i < n && chain_read(b, p[i], address, length, &at_s); i++) {
        }
    } else if (inst == INST_BULK_READ && n >= 5u && n % 5u == 0u) {
        double at_s = end_s;
        for (size_t i = 0; i < n && chain_read(b, p[i], u16_at(&p[i + 1u]), u16_at(&p[i + 3u]), &at_s); i += 5u) {
        }
    }
}

/* ServoBus._handle */
static void handle(xlb_bank_t *b, const packet_t *pk, double end_s)
{
    if (pk->packet_id == BROADCAST_ID) {
        if (pk->crc_ok) {
            handle_broadcast(b, pk, end_s);
        }
        return;
    }
    double at_s = end_s;
    uint8_t idx[XLB_MAX_SERVOS];
    size_t count = listening(b, false, pk->packet_id, idx);
    for (size_t k = 0; k < count; k++) {
        servo_t *s = &b->servos[idx[k]];
        if (!pk->crc_ok) {
            /* The ID may itself be damaged; a servo that matched it reports
             * the CRC error if it would have answered that instruction. */
            if (answers(s, pk->instruction)) {
                at_s = reply(b, s, ERR_CRC, NULL, 0u, at_s);
            }
            continue;
        }
        uint8_t params[XLB_TABLE_SIZE];
        size_t n_params;
        int after;
        uint32_t error = execute(s, pk, params, &n_params, &after);
        if (answers(s, pk->instruction)) {
            at_s = reply(b, s, error, params, n_params, at_s);
        }
        if (after == AFTER_REBOOT) {
            power_on(s);
        } else if (after == AFTER_FACTORY_RESET) {
            factory_reset(s, pk->params[0]);
        }
    }
}

/* --- PacketParser ----------------------------------------------------------- */
static void rx_drop(xlb_bank_t *b, size_t n)
{
    memmove(b->rx, &b->rx[n], b->rx_len - n);
    b->rx_len -= n;
}

/* PacketParser._find_header: the first FF FF FD that is not a stuffed FF FF FD FD. */
static long find_header(const uint8_t *buf, size_t len)
{
    for (size_t i = 0; i + 3u <= len; i++) {
        if (is_pattern(&buf[i])) {
            if (i + 3u >= len || buf[i + 3u] != 0xFDu) {
                return (long)i;
            }
        }
    }
    return -1;
}

/* PacketParser._take_one; handles the packet it takes. False: it needs more bytes. */
static bool take_one(xlb_bank_t *b, double end_s)
{
    uint8_t *buf = b->rx;
    for (;;) {
        long start = find_header(buf, b->rx_len);
        if (start < 0) {
            /* Keep a possible partial header (up to 2 bytes) for the next feed. */
            size_t keep = 0, len = b->rx_len;
            if (len >= 2u && buf[len - 2u] == 0xFFu && buf[len - 1u] == 0xFFu) {
                keep = 2u;
            } else if (len >= 1u && buf[len - 1u] == 0xFFu) {
                keep = 1u;
            }
            rx_drop(b, len - keep);
            return false;
        }
        rx_drop(b, (size_t)start);
        if (b->rx_len >= 4u && buf[3] != 0x00u) {
            rx_drop(b, 1u); /* FF FF FD with a bad reserved byte: noise */
            continue;
        }
        if (b->rx_len < HEADER_LEN) {
            return false;
        }
        size_t length = u16_at(&buf[5]);
        if (length < 3u || length > XLB_MAX_PACKET_LENGTH) {
            rx_drop(b, 1u); /* not a real header after all; hunt again past it */
            continue;
        }
        size_t total = HEADER_LEN + length;
        if (b->rx_len < total) {
            return false;
        }
        uint8_t frame[HEADER_LEN + XLB_MAX_PACKET_LENGTH];
        memcpy(frame, buf, total);
        rx_drop(b, total);
        uint16_t received_crc = (uint16_t)u16_at(&frame[total - 2u]);
        const uint8_t *body = &frame[HEADER_LEN];
        size_t body_len = length - 2u;
        packet_t pk;
        pk.packet_id = frame[4];
        if (crc16(frame, total - 2u, 0u) != received_crc) {
            pk.instruction = body[0];
            pk.params = body + 1;
            pk.n_params = body_len - 1u;
            pk.crc_ok = false;
            handle(b, &pk, end_s);
            return true;
        }
        /* unstuff(): drop the 0xFD after each FF FF FD of the received region */
        uint8_t plain[XLB_MAX_PACKET_LENGTH];
        size_t n = 0;
        for (size_t i = 0; i < body_len; i++) {
            plain[n++] = body[i];
            if (body[i] == 0xFDu && i >= 2u && body[i - 2u] == 0xFFu && body[i - 1u] == 0xFFu) {
                i++; /* the stuffed byte */
            }
        }
        pk.instruction = plain[0];
        pk.params = plain + 1;
        pk.n_params = n - 1u;
        pk.crc_ok = true;
        handle(b, &pk, end_s);
        return true;
    }
}

/* PacketParser.feed, handling each packet as it completes. Feeding in chunks
 * is the same as feeding at once: whenever take_one needs more bytes, what it
 * keeps is less than one packet, and it decides the same with more behind it. */
static void parser_feed(xlb_bank_t *b, const uint8_t *data, size_t len, double end_s)
{
    while (len) {
        size_t room = RX_CAPACITY - b->rx_len;
        size_t n = len < room ? len : room;
        memcpy(&b->rx[b->rx_len], data, n);
        b->rx_len += n;
        data += n;
        len -= n;
        while (take_one(b, end_s)) {
        }
    }
}

/* --- the exported bank ------------------------------------------------------ */
uint32_t xlb_api_version(void) { return XLB_API_VERSION; }
size_t xlb_bank_size(void) { return sizeof(xlb_bank_t); }
size_t xlb_port_size(void) { return sizeof(xlb_port_t); }
size_t xlb_faults_size(void) { return sizeof(xlb_faults_t); }
size_t xlb_model_size(void) { return sizeof(xlb_model_t); }

static bool aligned(const void *p) { return p != NULL && ((uintptr_t)p % 8u) == 0u; }

int xlb_bank_init(xlb_bank_t *b, uint32_t master_baud_bps)
{
    if (!aligned(b) || master_baud_bps == 0u) {
        return XLB_ERR_ARG;
    }
    memset(b, 0, sizeof *b);
    b->master_baud_bps = master_baud_bps;
    return XLB_OK;
}

int xlb_set_master_baud(xlb_bank_t *b, uint32_t master_baud_bps)
{
    if (b == NULL || master_baud_bps == 0u) {
        return XLB_ERR_ARG;
    }
    b->master_baud_bps = master_baud_bps;
    return XLB_OK;
}

uint32_t xlb_master_baud(const xlb_bank_t *b) { return b != NULL ? b->master_baud_bps : 0u; }
double xlb_byte_time_s(const xlb_bank_t *b) { return byte_time_s(b); }

static bool model_ok(const xlb_model_t *m)
{
    return m != NULL && m->voltage_code >= 0 && m->voltage_code <= 255 && m->temperature_code >= 0 &&
           m->temperature_code <= 255 && m->firmware_version >= 0 && m->firmware_version <= 255 &&
           m->center_tick >= 0 && m->center_tick <= 1023;
}

/* Xl320Servo.__init__ */
static servo_t *new_servo(xlb_bank_t *b, const xlb_model_t *model, joint_kind_t kind)
{
    servo_t *s = &b->servos[b->n_servos];
    memset(s, 0, sizeof *s);
    s->model = *model;
    s->kind = kind;
    return s;
}

static int start_servo(xlb_bank_t *b, servo_t *s, uint32_t servo_id)
{
    load_eeprom_defaults(s, false, false);
    s->mem[A_ID] = (uint8_t)servo_id;
    power_on(s);
    return (int)b->n_servos++;
}

/* Whether a servo of this ID and model can join the bank. */
static int can_add(const xlb_bank_t *b, uint32_t servo_id, const xlb_model_t *model)
{
    if (b == NULL || servo_id > 255u || !model_ok(model)) {
        return XLB_ERR_ARG;
    }
    return b->n_servos == XLB_MAX_SERVOS ? XLB_ERR_FULL : XLB_OK;
}

int xlb_add_first_order(xlb_bank_t *b, uint32_t servo_id, const xlb_model_t *model, double position_rad,
                        double time_constant_s, double stiffness_nm_per_rad)
{
    int err = can_add(b, servo_id, model);
    if (err != XLB_OK) {
        return err;
    }
    servo_t *s = new_servo(b, model, JOINT_FIRST_ORDER);
    s->position_rad = position_rad;
    s->time_constant_s = time_constant_s;
    s->stiffness = stiffness_nm_per_rad;
    return start_servo(b, s, servo_id);
}

int xlb_add_external(xlb_bank_t *b, uint32_t servo_id, const xlb_model_t *model, double friction_nm,
                     double position_gain, double velocity_gain, double position_rad, double velocity_rad_s,
                     double effort_nm)
{
    int err = can_add(b, servo_id, model);
    if (err != XLB_OK) {
        return err;
    }
    servo_t *s = new_servo(b, model, JOINT_EXTERNAL);
    s->friction_nm = friction_nm;
    s->kp = position_gain;
    s->kd = velocity_gain;
    s->position_rad = position_rad;
    s->velocity_rad_s = velocity_rad_s;
    s->effort_nm = effort_nm;
    s->slot = b->n_external;
    b->external[b->n_external++] = b->n_servos;
    return start_servo(b, s, servo_id);
}

size_t xlb_servo_count(const xlb_bank_t *b) { return b != NULL ? b->n_servos : 0u; }
size_t xlb_external_count(const xlb_bank_t *b) { return b != NULL ? b->n_external : 0u; }

static servo_t *servo_at(xlb_bank_t *b, size_t index)
{
    return (b != NULL && index < b->n_servos) ? &b->servos[index] : NULL;
}

uint8_t *xlb_servo_table(xlb_bank_t *b, size_t index)
{
    servo_t *s = servo_at(b, index);
    return s != NULL ? s->mem : NULL;
}

xlb_faults_t *xlb_servo_faults(xlb_bank_t *b, size_t index)
{
    servo_t *s = servo_at(b, index);
    return s != NULL ? &s->faults : NULL;
}

int xlb_servo_power_on(xlb_bank_t *b, size_t index)
{
    servo_t *s = servo_at(b, index);
    if (s == NULL) {
        return XLB_ERR_ARG;
    }
    power_on(s);
    return XLB_OK;
}

int xlb_servo_joint_state(const xlb_bank_t *b, size_t index, double out[3])
{
    if (b == NULL || index >= b->n_servos || out == NULL) {
        return XLB_ERR_ARG;
    }
    const servo_t *s = &b->servos[index];
    out[0] = s->position_rad;
    out[1] = s->velocity_rad_s;
    out[2] = s->effort_nm;
    return XLB_OK;
}

void xlb_write(xlb_bank_t *b, const uint8_t *data, size_t len, double now_s)
{
    if (b == NULL || (data == NULL && len)) {
        return;
    }
    double start_s = py_max(now_s, b->wire_free_s);
    double end_s = start_s + (double)len * byte_time_s(b);
    b->wire_free_s = end_s;
    parser_feed(b, data, len, end_s);
}

size_t xlb_read(xlb_bank_t *b, bool all, double now_s, uint8_t *dst, size_t cap)
{
    if (b == NULL) {
        return 0u;
    }
    return bus_read(b, all, now_s, dst, dst != NULL ? cap : 0u, NULL, 0u);
}

bool xlb_next_reply_time(const xlb_bank_t *b, double *out)
{
    if (b == NULL || !b->reply_count) {
        return false;
    }
    *out = b->replies[b->reply_head].start_s + (double)(b->delivered + 1u) * byte_time_s(b);
    return true;
}

double xlb_wire_free_s(const xlb_bank_t *b) { return b != NULL ? b->wire_free_s : 0.0; }

double xlb_max_return_delay_s(const xlb_bank_t *b)
{
    /* max() of mem * 2e-6 is (max mem) * 2e-6: rounding is monotonic. */
    if (b == NULL || !b->n_servos) {
        return 0.0;
    }
    uint8_t most = 0;
    for (uint32_t i = 0; i < b->n_servos; i++) {
        if (b->servos[i].mem[A_RETURN_DELAY] > most) {
            most = b->servos[i].mem[A_RETURN_DELAY];
        }
    }
    return (double)most * 2e-6;
}

uint32_t xlb_replies_dropped(const xlb_bank_t *b) { return b != NULL ? b->replies_dropped : 0u; }

void xlb_update(xlb_bank_t *b, double dt_s)
{
    if (b == NULL) {
        return;
    }
    for (uint32_t i = 0; i < b->n_servos; i++) {
        servo_update(&b->servos[i], dt_s);
    }
}

int xlb_set_joint_states(xlb_bank_t *b, const double *states, size_t n)
{
    if (b == NULL || n != b->n_external || (states == NULL && n)) {
        return XLB_ERR_ARG;
    }
    for (size_t k = 0; k < n; k++) {
        servo_t *s = &b->servos[b->external[k]];
        s->position_rad = states[k];
        s->velocity_rad_s = states[n + k];
        s->effort_nm = states[2u * n + k];
    }
    return XLB_OK;
}

uint64_t xlb_take_commands(xlb_bank_t *b, double *out)
{
    if (b == NULL || out == NULL) {
        return 0u;
    }
    uint32_t pending = 0u, position = 0u;
    size_t n_position = 0;
    for (uint32_t k = 0; k < b->n_external; k++) {
        const servo_t *s = &b->servos[b->external[k]];
        if (s->command_pending) {
            pending |= 1u << k;
            if (s->command_mode == XLB_MODE_POSITION) {
                position |= 1u << k;
                n_position++;
            }
        }
    }
    size_t j = 0;
    for (uint32_t k = 0; k < b->n_external; k++) {
        servo_t *s = &b->servos[b->external[k]];
        if (s->command_pending && s->command_mode == XLB_MODE_POSITION) {
            out[j] = s->command_target_rad;
            out[n_position + j] = s->command_velocity_rad_s;
            out[2u * n_position + j] = s->command_force_nm;
            j++;
        }
        s->command_pending = false;
    }
    return ((uint64_t)pending << 32) | position;
}

uint64_t xlb_step(xlb_bank_t *b, double dt_s, double *out)
{
    xlb_update(b, dt_s);
    return xlb_take_commands(b, out);
}

int xlb_external_params(const xlb_bank_t *b, size_t slot, double out[3])
{
    if (b == NULL || slot >= b->n_external || out == NULL) {
        return XLB_ERR_ARG;
    }
    const servo_t *s = &b->servos[b->external[slot]];
    out[0] = s->friction_nm;
    out[1] = s->kp;
    out[2] = s->kd;
    return XLB_OK;
}

/* --- LockstepBusPort -------------------------------------------------------- */
int xlb_port_init(xlb_port_t *p, xlb_bank_t *bank)
{
    if (!aligned(p) || bank == NULL) {
        return XLB_ERR_ARG;
    }
    memset(p, 0, sizeof *p);
    p->bank = bank;
    return XLB_OK;
}

void xlb_port_set_origin(xlb_port_t *p, double origin_s)
{
    if (p != NULL) {
        p->origin_s = origin_s;
    }
}

double xlb_port_origin(const xlb_port_t *p) { return p != NULL ? p->origin_s : 0.0; }
xlb_port_stats_t *xlb_port_stats(xlb_port_t *p) { return p != NULL ? &p->stats : NULL; }

void xlb_port_write(xlb_port_t *p, int64_t now_us, const uint8_t *data, size_t len)
{
    if (p == NULL || (data == NULL && len)) {
        return;
    }
    xlb_bank_t *bus = p->bank;
    bus_read(bus, true, 0.0, NULL, 0u, NULL, 0u); /* whatever is still on its way is not the answer to this */
    p->fifo_start = p->fifo_len = 0u;
    p->taken = p->total = 0u;
    p->head_len = 0u;
    double start_s = py_max(p->origin_s + (double)now_us * 1e-6, p->wire_free_s);
    xlb_write(bus, data, len, start_s);
    p->wire_free_s = start_s + (double)len * byte_time_s(bus);
    p->last_s = p->wire_free_s;
    p->stats.writes++;
    p->stats.bytes_written += len;
}

/* LockstepBusPort._read_timed: one packet at a time, checking the silence before each. */
static size_t read_timed(xlb_port_t *p, size_t cap, double timeout_s, uint8_t *dst, size_t dst_cap)
{
    xlb_bank_t *bus = p->bank;
    double byte_s = byte_time_s(bus);
    size_t out = 0;
    while (out < cap) {
        double next_s;
        if (!xlb_next_reply_time(bus, &next_s)) {
            break;
        }
        if (p->taken == 0u && next_s - p->last_s > timeout_s) {
            p->stats.idle_timeouts++;
            break;
        }
        size_t want = (p->total ? p->total : HEADER_LEN) - p->taken;
        size_t n = want < cap - out ? want : cap - out;
        /* Bytes of one packet are back to back: these n arrive by then. */
        uint8_t first[HEADER_LEN];
        size_t room = out < dst_cap ? dst_cap - out : 0u;
        uint8_t *where = room ? dst + out : NULL;
        size_t chunk = bus_read(bus, false, next_s + ((double)n - 0.5) * byte_s, where, room, first, HEADER_LEN);
        if (!chunk) {
            break;
        }
        out += chunk;
        p->last_s = next_s + (double)(chunk - 1u) * byte_s;
        p->taken += chunk;
        if (p->total == 0u) {
            size_t add = HEADER_LEN - p->head_len;
            add = add < chunk ? add : chunk;
            memcpy(&p->head[p->head_len], first, add);
            p->head_len += add;
            if (p->head_len == HEADER_LEN) {
                if (is_pattern(p->head) && p->head[3] == 0x00u) {
                    p->total = HEADER_LEN + u16_at(&p->head[5]);
                } else {
                    p->total = p->taken; /* noise: look for a packet at the next byte */
                }
            }
        }
        if (p->total && p->taken >= p->total) {
            p->taken = p->total = 0u;
            p->head_len = 0u;
        }
    }
    p->stats.bytes_read += out;
    return out;
}

size_t xlb_port_read(xlb_port_t *p, int64_t now_us, size_t cap, int64_t idle_timeout_us, uint8_t *dst,
                     size_t dst_cap)
{
    (void)now_us;
    if (p == NULL) {
        return 0u;
    }
    if (dst == NULL) {
        dst_cap = 0u;
    }
    xlb_bank_t *bus = p->bank;
    p->stats.reads++;
    double timeout_s = (double)idle_timeout_us * 1e-6;
    if (p->fifo_len || xlb_max_return_delay_s(bus) <= timeout_s) {
        /* No silence can outlast the timeout: every status packet of this
         * request reaches the master. Take them all into the receive FIFO. */
        if (p->fifo_start) {
            memmove(p->fifo, &p->fifo[p->fifo_start], p->fifo_len);
            p->fifo_start = 0u;
        }
        size_t room = XLB_REPLY_CAPACITY - p->fifo_len;
        size_t got = bus_read(bus, true, 0.0, &p->fifo[p->fifo_len], room, NULL, 0u);
        p->fifo_len += got < room ? got : room;
        size_t out = cap < p->fifo_len ? cap : p->fifo_len;
        if (out && dst_cap) {
            memcpy(dst, &p->fifo[p->fifo_start], out < dst_cap ? out : dst_cap);
        }
        p->fifo_start += out;
        p->fifo_len -= out;
        if (!p->fifo_len) {
            p->fifo_start = 0u;
        }
        if (out < cap) {
            p->stats.idle_timeouts++; /* the master waited for more than came */
        }
        p->stats.bytes_read += out;
        return out;
    }
    return read_timed(p, cap, timeout_s, dst, dst_cap);
}

size_t xlb_port_bus_fn(void *user, uint32_t now_us, const uint8_t *tx, size_t tx_len, uint8_t *rx, size_t rx_cap,
                       uint32_t idle_timeout_us)
{
    xlb_port_t *p = user;
    if (tx_len) {
        xlb_port_write(p, now_us, tx, tx_len);
        return 0u;
    }
    size_t n = xlb_port_read(p, now_us, rx_cap, idle_timeout_us, rx, rx_cap);
    return n < rx_cap ? n : rx_cap;
}
