/*
 * fil_loop: FirmwareInTheLoop.step() in C (fil_loop.h). Each part below
 * names the lines of sim/fil.py it does; the values are computed with the
 * same operations in the same order (the build has -ffp-contract=off).
 */
#define _POSIX_C_SOURCE 200809L
#include "fil_loop.h"

#include <math.h>
#include <string.h>
#include <time.h>

#include "link.h"

#define MASK32 0xFFFFFFFFu
/* The record header: version, type, flags, seq (link.h). */
_Static_assert(LINK_HEADER_LEN == 5u, "a raw message starts with the 5-byte link header");

size_t xfl_loop_size(void) { return sizeof(xfl_loop_t); }

int xfl_attach(xfl_loop_t *loop, xlw_world_t *world, const xfl_firmware_api_t *api, void *fw)
{
    if (loop == NULL || world == NULL || api == NULL || fw == NULL || api->exchange == NULL ||
        api->next_due_us == NULL || api->time_us == NULL) {
        return XFL_ERR_ARG;
    }
    memset(loop, 0, sizeof *loop);
    loop->world = world;
    loop->fw_api = *api;
    loop->fw = fw;
    return 0;
}

static double thread_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* round(x) & 0xFFFFFFFF of Python, for the firmware times here (|x| < 2^63):
 * nearbyint() rounds half to even in the default rounding mode, as round(). */
static uint32_t round_us(double x) { return (uint32_t)(uint64_t)(int64_t)nearbyint(x); }

/* struct.pack('f', x): the float nearest x; a finite x beyond a float's range is refused. */
static int put_float(uint8_t *p, double x)
{
    float f = (float)x;
    if (isinf(f) && !isinf(x)) {
        return -1;
    }
    memcpy(p, &f, sizeof f); /* little-endian host: the wire's order (bullet_world runs on x86-64) */
    return 0;
}

static void put_u16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

/* One raw message (header + payload of @p len bytes at raw) framed onto the queue. */
static int queue_frame(xfl_loop_t *L, const uint8_t *raw, size_t len)
{
    if (XFL_QUEUE_BYTES - L->queued < LINK_FRAME_BUF_LEN(len - LINK_HEADER_LEN)) {
        return XFL_ERR_QUEUE;
    }
    link_result_t r = link_frame_encode_raw(raw, len, L->queue + L->queued, XFL_QUEUE_BYTES - L->queued);
    if (r.err != CIQR_OK) {
        return XFL_ERR_ARG;
    }
    L->queued += r.len;
    return 0;
}

static uint32_t next_seq(xfl_loop_t *L)
{
    L->seq = (L->seq + 1u) & 0xFFFFu;
    return L->seq;
}

static void header(uint8_t *raw, uint8_t type, uint8_t flags, uint32_t seq)
{
    raw[0] = LINK_PROTOCOL_VERSION;
    raw[1] = type;
    raw[2] = flags;
    put_u16(raw + 3, seq);
}

/* sensor_inject_record(seq, round((sample.time_s - boot_s) * 1e6), gyro, accel) */
static int queue_sample(xfl_loop_t *L, const double *sample)
{
    uint8_t raw[LINK_HEADER_LEN + LINK_SENSOR_INJECT_LEN];
    header(raw, LINK_MSG_SENSOR_INJECT, 0u, next_seq(L));
    uint8_t *p = raw + LINK_HEADER_LEN;
    put_u32(p, round_us((sample[0] - L->boot_s) * 1e6));
    p[4] = 0u; /* no magnetometer */
    for (int i = 0; i < 6; i++) {
        if (put_float(p + 5 + 4 * i, sample[1 + i]) != 0) {
            return XFL_ERR_FLOAT;
        }
    }
    memset(p + 29, 0, 12); /* mag 0.0, 0.0, 0.0 */
    return queue_frame(L, raw, sizeof raw);
}

/* position_fix_record(seq, now_us // 1000, x, y, yaw): quality 100, SIMULATOR, heading valid */
static int queue_fix(xfl_loop_t *L, double x, double y, double yaw)
{
    uint8_t raw[LINK_HEADER_LEN + LINK_POSITION_FIX_LEN];
    header(raw, LINK_MSG_POSITION_FIX, 0u, next_seq(L));
    uint8_t *p = raw + LINK_HEADER_LEN;
    put_u32(p, L->now_us / 1000u);
    if (put_float(p + 4, x) != 0 || put_float(p + 8, y) != 0 || put_float(p + 12, yaw) != 0) {
        return XFL_ERR_FLOAT;
    }
    p[16] = 100u;
    p[17] = LINK_POS_SIMULATOR;
    p[18] = 1u;
    return queue_frame(L, raw, sizeof raw);
}

/* time_step_record(seq, step_flags, advance_us) */
static int queue_time_step(xfl_loop_t *L, uint32_t advance_us)
{
    uint8_t raw[LINK_HEADER_LEN + LINK_TIME_STEP_LEN];
    header(raw, LINK_MSG_TIME_STEP, (uint8_t)L->step_flags, next_seq(L));
    put_u32(raw + LINK_HEADER_LEN, advance_us);
    return queue_frame(L, raw, sizeof raw);
}

#define RAD_TO_DEG (180.0 / 3.14159265358979323846) /* CPython's math.degrees: x * (180.0 / pi) */

/* FirmwareInTheLoop._truth() and _yaw_tilt_deg(): a trajectory row at time_s, and the fix. */
static int truth(xfl_loop_t *L)
{
    if (!L->pose_valid) {
        if (xlw_body_pose(L->world, L->pose_pos, L->pose_orn) != 0) {
            return XFL_ERR_BULLET;
        }
        L->pose_valid = 1;
    }
    const double x = L->pose_orn[0], y = L->pose_orn[1], z = L->pose_orn[2], w = L->pose_orn[3];
    const double yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)) * RAD_TO_DEG;
    double up_z = 1.0 - 2.0 * (x * x + y * y);
    up_z = up_z < 1.0 ? up_z : 1.0;   /* min(1.0, up_z) */
    up_z = up_z > -1.0 ? up_z : -1.0; /* max(-1.0, ...) */
    const double tilt = acos(up_z) * RAD_TO_DEG;
    double *row = L->traj + XFL_TRAJ_DOUBLES * L->n_traj++;
    row[0] = L->time_s;
    row[1] = L->pose_pos[0];
    row[2] = L->pose_pos[1];
    row[3] = yaw;
    row[4] = tilt;
    if (L->send_fix) {
        L->fixes++;
        return queue_fix(L, L->pose_pos[0], L->pose_pos[1], yaw);
    }
    return 0;
}

/* FirmwareInTheLoop._flush_queued(): the queue to the firmware, its output
 * taken, its due time read, its clock checked. */
static int deliver(xfl_loop_t *L)
{
    const xfl_firmware_api_t *a = &L->fw_api;
    double t0 = L->timed ? thread_cpu_s() : 0.0;
    /* All the firmware has sent fits (its transmit queue is smaller); a full
     * buffer would leave the rest for the binding to pull. */
    size_t n = a->exchange(L->fw, L->queue, L->queued, L->out, XFL_OUT_BYTES);
    L->queued = 0u;
    L->out_len = n;
    L->deliveries++;
    L->due_us = a->next_due_us(L->fw);
    const uint32_t now = a->time_us(L->fw);
    if (L->timed) {
        L->exchange_cpu_s += thread_cpu_s() - t0;
    }
    if (now != L->queued_target_us) {
        return XFL_LOST;
    }
    return n > 0u || L->stop_after_exchange ? XFL_OUTPUT : XFL_DONE;
}

/* world.step(1) through the native stepper; the pose after it is the truth of the next step. */
static int physics(xfl_loop_t *L)
{
    double t0 = L->timed ? thread_cpu_s() : 0.0;
    int64_t done = xlw_step(L->world, 1, L->dt_s, &L->time_s, L->samples, 64u, &L->n_samples, 64u);
    if (L->timed) {
        L->world_cpu_s += thread_cpu_s() - t0;
    }
    if (done < 0) {
        return done == XLW_ERR_IMU ? XFL_ERR_IMU : XFL_ERR_BULLET;
    }
    if (done == 0) {
        return XFL_NEED_NOISE;
    }
    memcpy(L->pose_pos, L->world->body_pos, sizeof L->pose_pos);
    memcpy(L->pose_orn, L->world->body_orn, sizeof L->pose_orn);
    L->pose_valid = 1;
    return 0;
}

int xfl_run(xfl_loop_t *L, int64_t n)
{
    if (L == NULL || n < 0) {
        return XFL_ERR_ARG;
    }
    L->steps_done = L->imu_samples = L->fixes = L->time_steps = 0;
    L->out_len = 0u;
    L->pose_valid = 0; /* Python may have moved the world since the last call */
    for (;;) {
        if (L->physics_pending) {
            int r = physics(L);
            if (r != 0) {
                return r;
            }
            L->physics_pending = 0;
            L->steps_done++;
            L->now_us = L->target_us; /* world.time_s is now t + dt_s */
        }
        if (L->steps_done == n) {
            /* step()'s final deliver() */
            return L->queued > 0u ? deliver(L) : XFL_DONE;
        }
        const double t = L->time_s;
        const int fix_due = t + 1e-9 >= L->next_sample_s;
        if (fix_due && L->n_traj == XFL_TRAJ_ROWS) {
            return XFL_TRAJ_FULL;
        }
        for (size_t i = 0; i < L->n_samples; i++) {
            int r = queue_sample(L, L->samples + XLI_SAMPLE_DOUBLES * i);
            if (r != 0) {
                return r;
            }
            L->imu_samples++;
        }
        L->n_samples = 0u;
        if (fix_due) {
            L->next_sample_s += L->sample_period_s;
            int r = truth(L);
            if (r != 0) {
                return r;
            }
        }
        L->target_us = round_us((t + L->dt_s - L->boot_s) * 1e6); /* _fw_us(t + dt_s) */
        int r = queue_time_step(L, (L->target_us - L->now_us) & MASK32);
        if (r != 0) {
            return r;
        }
        L->time_steps++;
        L->queued_target_us = L->target_us;
        L->physics_pending = 1;
        /* A step that reaches the firmware's due time is delivered before its physics. */
        if (((L->target_us - L->due_us) & MASK32) < 0x80000000u) {
            r = deliver(L);
            if (r != XFL_DONE) {
                return r;
            }
        }
    }
}
