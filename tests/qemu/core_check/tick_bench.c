/*
 * The firmware's control tick, timed on a core: the whole application
 * (ctrl and every module) trotting twelve emulated XL-320s, with a bench
 * hal.h below it: time set by this program to each task's due time, the
 * servo bus on sim/native's XL-320 bank (the simulator's native servo
 * emulator, in firmware time like the in-process port), the link fed with
 * ARM and MODE_SET frames encoded by the link module, no IMU, no flash.
 *
 * Output: "counts ctrl_tick TOTAL TICKS" over the measured ticks and
 * "counts ctrl_tick_max MAX 1" for the longest, in SysTick counts with the
 * emulator's own counts taken out (on the board those are the servos', and
 * the wire time is waiting, not work). Built by tests/qemu/qemu_core.py for
 * the Cortex-M3 (soft float) and run on QEMU mps2-an385 with -icount, where
 * counts turn into instructions. Bench code, not firmware.
 *
 * The same program is built for the host (CMake ciqr_bench_tick, with
 * core_check_host.c): tools/bench.py counts its instructions under callgrind
 * inside bench_measured_poll() with hal_bus_write/hal_bus_read toggled out
 * (the emulator), and divides by the ticks it prints. Argument "telemetry
 * HZ": the host asks for telemetry at HZ first; without it the firmware's
 * default (telem.rate_hz) runs. HZ "off" switches telemetry off, "tick" asks
 * for it at the control rate (a frame every tick), whatever the tree's
 * ctrl.rate_hz; the program prints that rate ("ctrl_rate_hz N").
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ctrl.h"
#include "hal.h"
#include "link.h"
#include "xl320_bank.h"

void out_str(const char *s);
void out_exit(int code);
uint32_t out_counter(void);
void out_u32_line(const char *name, uint32_t total, uint32_t calls);

#define BANK_BYTES (640u * 1024u)
#define PORT_BYTES (320u * 1024u)
static uint64_t s_bank[BANK_BYTES / 8u];
static uint64_t s_port[PORT_BYTES / 8u];
static ctrl_t s_ctrl;
static uint32_t s_now_us;
static uint32_t s_bus_counts; /* counts spent in the emulator, taken out of the tick */
static uint8_t s_rx[256];
static size_t s_rx_len, s_rx_pos;
static uint16_t s_seq = 1u;

/* ---- the bench's hal.h ----------------------------------------------------- */

void hal_init(void) {}
const char *hal_board_name(void) { return "bench"; }
hal_reset_reason_t hal_reset_reason(void) { return HAL_RESET_POWER_ON; }
uint32_t hal_fault_detail(void) { return 0u; }
uint32_t hal_board_flags(void) { return HAL_FLAG_IMU_ABSENT; }
void hal_reboot(void) {}
uint32_t hal_time_us(void) { return s_now_us; }
ciqr_err_t hal_time_advance(uint32_t us)
{
    (void)us;
    return CIQR_ERR_STATE;
}

size_t hal_link_read(uint8_t *buf, size_t cap)
{
    size_t n = s_rx_len - s_rx_pos < cap ? s_rx_len - s_rx_pos : cap;
    memcpy(buf, &s_rx[s_rx_pos], n);
    s_rx_pos += n;
    return n;
}

size_t hal_link_write(const uint8_t *data, size_t len)
{
    (void)data;
    return len; /* telemetry and answers: encoded, then dropped */
}

ciqr_err_t hal_link_set_baud(uint32_t baud)
{
    (void)baud;
    return CIQR_OK;
}

ciqr_err_t hal_bus_set_baud(uint32_t baud)
{
    return xlb_set_master_baud((xlb_bank_t *)s_bank, baud) == XLB_OK ? CIQR_OK : CIQR_ERR_RANGE;
}

void hal_bus_write(const uint8_t *data, size_t len)
{
    uint32_t t0 = out_counter();
    (void)xlb_port_bus_fn(s_port, s_now_us, data, len, NULL, 0u, 0u);
    s_bus_counts += (out_counter() - t0) & 0xFFFFFFu;
}

size_t hal_bus_read(uint8_t *buf, size_t cap, uint32_t idle_timeout_us)
{
    uint32_t t0 = out_counter();
    size_t n = xlb_port_bus_fn(s_port, s_now_us, NULL, 0u, buf, cap, idle_timeout_us);
    s_bus_counts += (out_counter() - t0) & 0xFFFFFFu;
    return n < cap ? n : cap;
}

ciqr_err_t hal_imu_read(hal_imu_sample_t *out)
{
    (void)out;
    return CIQR_ERR_DEVICE;
}

#ifdef TICK_BENCH_STORE_SETTINGS
/* The hal.h of trees before the damage library (tools/bench.py's baseline, main at 2557cba). */
ciqr_err_t hal_store_location(hal_store_id_t id, store_flash_t *flash, store_settings_t *area)
#else
ciqr_err_t hal_store_location(hal_store_id_t id, store_flash_t *flash, flash_area_t *area)
#endif
{
    (void)id;
    (void)flash;
    (void)area;
    return CIQR_ERR_FLASH; /* runs on defaults */
}

void hal_watchdog_start(uint32_t timeout_ms) { (void)timeout_ms; }
void hal_watchdog_kick(void) {}

/* ---- the bench ---------------------------------------------------------------- */

static void send(uint8_t type, const uint8_t *payload, size_t len)
{
    if (s_rx_pos == s_rx_len) {
        s_rx_pos = s_rx_len = 0u; /* all taken: start the buffer again */
    }
    link_result_t r = link_frame_encode(type, s_seq++, 0u, payload, len, &s_rx[s_rx_len], sizeof s_rx - s_rx_len);
    if (r.err == CIQR_OK) {
        s_rx_len += r.len;
    }
}

/** Move firmware time to @p t_us; the servos' joints follow (the emulator's work, not timed). */
static void advance_to(uint32_t t_us)
{
    const uint32_t dt_us = t_us - s_now_us;
    if ((int32_t)dt_us > 0) {
        xlb_update((xlb_bank_t *)s_bank, (double)dt_us * 1e-6);
        s_now_us = t_us;
    }
}

/** Poll every task until @p until_us of firmware time; the host asks INFO twice a second (link.timeout_ms). */
static void run_until(uint32_t until_us)
{
    uint32_t asked_us = s_now_us;
    for (int guard = 0; guard < 100000 && (int32_t)(s_now_us - until_us) < 0; guard++) {
        if (s_now_us - asked_us >= 500000u) {
            send(LINK_MSG_INFO_REQ, NULL, 0u);
            asked_us = s_now_us;
        }
        uint32_t due = ctrl_next_due_us(&s_ctrl);
        advance_to((int32_t)(due - s_now_us) > 0 ? due : s_now_us + 1000u);
        ctrl_poll(&s_ctrl);
    }
}

/* The measured polls (one function, so callgrind can count inside it alone). */
void bench_measured_poll(void);
__attribute__((noinline)) void bench_measured_poll(void)
{
    ctrl_poll(&s_ctrl);
}

/* bench_run()'s telemetry: the firmware's default, off, at the control rate, or at a rate in Hz. */
#define TELEMETRY_DEFAULT (-1)
#define TELEMETRY_OFF 0
#define TELEMETRY_EVERY_TICK (-2)

static uint32_t ctrl_rate_hz(void)
{
    size_t index = 0u;
    uint32_t hz = 0u;
    if (params_find(ctrl_params(&s_ctrl), "ctrl.rate_hz", &index) != CIQR_OK ||
        params_get_u32(ctrl_params(&s_ctrl), index, &hz) != CIQR_OK) {
        return 0u;
    }
    return hz;
}

/* "ctrl_rate_hz N": the tree's control rate, for tools/bench.py and bench_cores.py (not a "counts" line). */
static void out_rate_line(uint32_t hz)
{
    char line[32] = "ctrl_rate_hz ";
    char digits[11];
    size_t n = 0u, at = strlen(line);
    do {
        digits[n++] = (char)('0' + hz % 10u);
        hz /= 10u;
    } while (hz != 0u && n < sizeof digits);
    while (n > 0u) {
        line[at++] = digits[--n];
    }
    line[at++] = '\n';
    line[at] = '\0';
    out_str(line);
}

static int bench_run(int32_t telemetry)
{
    const xlb_model_t model = {0.39, 114.0 * 2.0 * 3.14159265358979 / 60.0, 300.0 / 1024.0, 0.1, 512, 74, 32, 29};
    if (xlb_bank_size() > sizeof s_bank || xlb_port_size() > sizeof s_port ||
        xlb_bank_init((xlb_bank_t *)s_bank, 1000000u) != XLB_OK) {
        out_str("FAIL bench memory\ndone FAIL\n");
        out_exit(1);
    }
    for (uint32_t id = 1u; id <= 12u; id++) {
        (void)xlb_add_first_order((xlb_bank_t *)s_bank, id, &model, 0.0, 0.02, 2.0);
    }
    (void)xlb_port_init((xlb_port_t *)s_port, (xlb_bank_t *)s_bank);
    if (ctrl_init(&s_ctrl) != CIQR_OK) {
        out_str("FAIL ctrl_init\ndone FAIL\n");
        out_exit(1);
    }
    run_until(1000000u); /* start-up: pings, return delay */
    const uint8_t trot = LINK_MODE_TROT;
    send(LINK_MSG_ARM, NULL, 0u);
    send(LINK_MSG_MODE_SET, &trot, 1u);
    const uint32_t rate_hz = ctrl_rate_hz();
    if (telemetry != TELEMETRY_DEFAULT) {
        const uint32_t telemetry_hz = telemetry == TELEMETRY_EVERY_TICK ? rate_hz : (uint32_t)telemetry;
        uint8_t cfg[2] = {(uint8_t)telemetry_hz, (uint8_t)(telemetry_hz >> 8)};
        send(LINK_MSG_TELEMETRY_CONFIG, cfg, sizeof cfg);
    }
    run_until(3000000u); /* stand up, trot a while */
    uint32_t total = 0u, worst = 0u, ticks = 0u;
    for (int i = 0; i < 400 && ticks < 50u; i++) {
        uint32_t before = s_ctrl.ticks;
        advance_to(ctrl_next_due_us(&s_ctrl));
        s_bus_counts = 0u;
        uint32_t t0 = out_counter();
        bench_measured_poll();
        uint32_t dt = ((out_counter() - t0) & 0xFFFFFFu) - s_bus_counts;
        if (s_ctrl.ticks != before) {
            total += dt;
            worst = dt > worst ? dt : worst;
            ticks++;
        }
    }
    out_str(s_ctrl.armed && s_ctrl.mode == LINK_MODE_TROT && s_ctrl.sv.fault_mask == 0u ? "ok trotting\n"
                                                                                      : "FAIL not trotting\n");
    out_rate_line(rate_hz);
    out_u32_line("ctrl_tick", total, ticks);
    out_u32_line("ctrl_tick_max", worst, 1u);
    out_str("done ok\n");
    out_exit(0);
    return 0;
}

#ifdef TICK_BENCH_HOST
int main(int argc, char **argv)
{
    int32_t telemetry = TELEMETRY_DEFAULT;
    if (argc == 3 && strcmp(argv[1], "telemetry") == 0) {
        telemetry = strcmp(argv[2], "off") == 0    ? TELEMETRY_OFF
                    : strcmp(argv[2], "tick") == 0 ? TELEMETRY_EVERY_TICK
                                                   : (int32_t)atoi(argv[2]);
    }
    return bench_run(telemetry);
}
#else
int main(void)
{
    return bench_run(TELEMETRY_DEFAULT);
}
#endif
