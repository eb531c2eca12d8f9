/*
 * xl320_bank: the native twin of the simulator's XL-320 servo emulator.
 *
 * One bank is a half-duplex Dynamixel Protocol 2.0 bus with up to
 * XLB_MAX_SERVOS emulated XL-320s on it (sim/xl320.py + sim/servo_bus.py),
 * and a port is the firmware master's end of it in firmware time
 * (LockstepBusPort in sim/fil.py). The Python modules are the reference;
 * this twin must give the same status bytes, the same reply times and the
 * same motor commands, bit for bit (tests/python/test_native_bus.py holds
 * them together). It deliberately shares nothing with the firmware's own
 * Dynamixel master (firmware/lib/dxl), so the two still cross-check.
 *
 * Not modelled here: bus noise (the Python bus does it; the binding refuses
 * a noisy bus). No malloc: the caller provides the memory of a bank
 * (xlb_bank_size() bytes) and of a port (xlb_port_size() bytes), both 8-byte
 * aligned. Every function takes arbitrary bytes from the wire safely.
 *
 * Bounded where Python is not (documented, deterministic):
 *  - at most XLB_MAX_REPLIES status packets and XLB_REPLY_CAPACITY bytes of
 *    them wait for the master; a status packet that does not fit is dropped
 *    (it still takes its time on the wire) and counted in
 *    xlb_replies_dropped(). One packet of the largest length asking every
 *    servo for the whole table fits;
 *  - a port's receive FIFO holds XLB_REPLY_CAPACITY bytes (more can only
 *    arrive if someone else writes to the bank between two reads of one
 *    request); the excess is dropped.
 */
#ifndef XL320_BANK_H
#define XL320_BANK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define XLB_API_VERSION 1u

#define XLB_MAX_SERVOS 32u
#define XLB_TABLE_SIZE 53u
/** Largest LEN a servo accepts (dxl_protocol.MAX_PACKET_LENGTH). */
#define XLB_MAX_PACKET_LENGTH 1024u
#define XLB_MAX_REPLIES 4096u
#define XLB_REPLY_CAPACITY (128u * 1024u)

/* Return codes of the functions that can refuse their arguments. */
#define XLB_OK 0
#define XLB_ERR_ARG (-1)
#define XLB_ERR_FULL (-2)

/* Motor modes of a command to an external joint (the physics engine's). */
#define XLB_MODE_POSITION 1
#define XLB_MODE_VELOCITY 2

typedef struct xlb_bank xlb_bank_t;
typedef struct xlb_port xlb_port_t;

/** Xl320Model, with the values Python derives once taken as they are. */
typedef struct {
    double stall_torque_nm;
    double no_load_speed_rad_s; /* model.no_load_speed_rad_s */
    double deg_per_tick;
    double min_torque_fraction;
    int32_t center_tick;
    int32_t voltage_code;     /* round(supply_voltage_v * 10), 0..255 */
    int32_t temperature_code; /* round(temperature_c), 0..255 */
    int32_t firmware_version; /* 0..255 */
} xlb_model_t;

/** ServoFaults of one servo; the host reads and writes them in place. */
typedef struct {
    int32_t hardware_error_bits;
    bool no_reply;
    bool stuck;
} xlb_faults_t;

/** Traffic counters of a port (fil.BusStats). */
typedef struct {
    uint64_t writes;
    uint64_t reads;
    uint64_t bytes_written;
    uint64_t bytes_read;
    uint64_t idle_timeouts;
} xlb_port_stats_t;

uint32_t xlb_api_version(void);
size_t xlb_bank_size(void);
size_t xlb_port_size(void);
size_t xlb_faults_size(void);
size_t xlb_model_size(void);

/** An empty bus whose master runs at @p master_baud_bps (> 0). */
int xlb_bank_init(xlb_bank_t *b, uint32_t master_baud_bps);
int xlb_set_master_baud(xlb_bank_t *b, uint32_t master_baud_bps);
uint32_t xlb_master_baud(const xlb_bank_t *b);
double xlb_byte_time_s(const xlb_bank_t *b);

/**
 * Add a servo (Xl320Servo(servo_id, joint, model): factory defaults, then
 * power-on). A first-order joint is joint_backend.FirstOrderJoint integrated
 * here; an external joint is a physics engine's, whose state the host hands
 * over (xlb_set_joint_states) and which is driven by commands the host takes
 * (xlb_take_commands): relax = velocity motor, target 0, force = friction,
 * velocity gain 1; drive = position motor with gains kp, kd (world.PyBulletJoint).
 * Returns the servo's index, or a negative XLB_ERR_.
 */
int xlb_add_first_order(xlb_bank_t *b, uint32_t servo_id, const xlb_model_t *model, double position_rad,
                        double time_constant_s, double stiffness_nm_per_rad);
int xlb_add_external(xlb_bank_t *b, uint32_t servo_id, const xlb_model_t *model, double friction_nm,
                     double position_gain, double velocity_gain, double position_rad, double velocity_rad_s,
                     double effort_nm);

size_t xlb_servo_count(const xlb_bank_t *b);
/** Number of servos with an external joint; their slots follow the bus order. */
size_t xlb_external_count(const xlb_bank_t *b);
/** The control table (XLB_TABLE_SIZE bytes, always up to date), or NULL. */
uint8_t *xlb_servo_table(xlb_bank_t *b, size_t index);
xlb_faults_t *xlb_servo_faults(xlb_bank_t *b, size_t index);
int xlb_servo_power_on(xlb_bank_t *b, size_t index);
/** The joint's state (position, velocity, effort) as the servo senses it. */
int xlb_servo_joint_state(const xlb_bank_t *b, size_t index, double out[3]);

/** The master puts @p len bytes on the bus at bus time @p now_s. */
void xlb_write(xlb_bank_t *b, const uint8_t *data, size_t len, double now_s);
/**
 * Status bytes that reached the master by @p now_s (every queued byte when
 * @p all). Copies at most @p cap of them to @p dst; returns how many were
 * taken from the bus (never more than XLB_REPLY_CAPACITY).
 */
size_t xlb_read(xlb_bank_t *b, bool all, double now_s, uint8_t *dst, size_t cap);
/** When the next undelivered byte reaches the master: true and *out, or false. */
bool xlb_next_reply_time(const xlb_bank_t *b, double *out);
/** Bus time at which the master's last byte has been clocked in. */
double xlb_wire_free_s(const xlb_bank_t *b);
double xlb_max_return_delay_s(const xlb_bank_t *b);
uint32_t xlb_replies_dropped(const xlb_bank_t *b);

/** One control period of every servo (ServoBus.update). */
void xlb_update(xlb_bank_t *b, double dt_s);
/** The external joints' states, slot order: q[n], then v[n], then effort[n]. */
int xlb_set_joint_states(xlb_bank_t *b, const double *states, size_t n);
/**
 * The commands given to external joints since the last take, as the host
 * must send them: the position-mode ones, slot order, into @p out as
 * targets[k], then velocities[k], then forces[k] (k of them, out holds
 * 3 * xlb_external_count()). Returns (pending mask << 32) | position mask
 * over the slots; the velocity-mode ones are pending & ~position (their
 * values are fixed per joint: target 0, the friction, gain 1).
 */
uint64_t xlb_take_commands(xlb_bank_t *b, double *out);
/** xlb_update() then xlb_take_commands(): one physics step's servo work. */
uint64_t xlb_step(xlb_bank_t *b, double dt_s, double *out);
/** The fixed parameters of an external slot: friction, kp, kd. */
int xlb_external_params(const xlb_bank_t *b, size_t slot, double out[3]);

/* --- the firmware master's end, in firmware time (LockstepBusPort) -------- */
int xlb_port_init(xlb_port_t *p, xlb_bank_t *bank);
void xlb_port_set_origin(xlb_port_t *p, double origin_s);
double xlb_port_origin(const xlb_port_t *p);
xlb_port_stats_t *xlb_port_stats(xlb_port_t *p);
void xlb_port_write(xlb_port_t *p, int64_t now_us, const uint8_t *data, size_t len);
/**
 * Up to @p cap status bytes (LockstepBusPort.read); copies at most @p dst_cap
 * of them to @p dst and returns how many the Python port would return
 * (which can exceed @p cap only when status packets overlap on the wire).
 */
size_t xlb_port_read(xlb_port_t *p, int64_t now_us, size_t cap, int64_t idle_timeout_us, uint8_t *dst,
                     size_t dst_cap);
/** fil_bus_fn (firmware/src/fil/fil.h) with @p user the port. */
size_t xlb_port_bus_fn(void *user, uint32_t now_us, const uint8_t *tx, size_t tx_len, uint8_t *rx, size_t rx_cap,
                       uint32_t idle_timeout_us);

#endif /* XL320_BANK_H */
