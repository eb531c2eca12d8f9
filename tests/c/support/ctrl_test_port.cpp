// In-memory port of hal.h for the ctrl unit tests (see ctrl_test_port.hpp).
//
// The servo responder parses the instruction packets the firmware writes
// (header, length, CRC-16, byte stuffing: ROBOTIS e-manual, Protocol 2.0),
// executes them on twelve emulated XL-320 control tables and answers with
// status packets built the same way. Like the real bus (and
// sim/servo_bus.py), a Sync Read chain stops at the first listed servo that
// does not answer. Time does not pass on the bus: in lockstep the clock
// moves only by hal_time_advance(), otherwise by ctrl_test_set_time_us().
#include "ctrl_test_port.hpp"

#include <algorithm>
#include <climits>
#include <cstring>
#include <deque>

namespace {

constexpr unsigned kServos = 12;
constexpr uint32_t kSector = 0x4000u;
constexpr uint32_t kBase = 0x08000000u;
constexpr uint32_t kProgramSize = 4u;
constexpr uint8_t kBroadcast = 0xFE;
constexpr uint8_t kAlert = 0x80;
enum : uint8_t { kPing = 0x01, kRead = 0x02, kWrite = 0x03, kStatus = 0x55, kSyncRead = 0x82, kSyncWrite = 0x83 };
enum : uint8_t { kErrInstruction = 2, kErrDataLength = 5, kErrAccess = 7 };

struct Port {
    bool lockstep = true;
    uint32_t time_us = 0;
    std::deque<uint8_t> link_in;
    std::vector<uint8_t> link_out;
    size_t link_capacity = SIZE_MAX;
    std::deque<uint8_t> bus_reply;
    std::vector<ctrl_test_packet_t> bus_log;
    size_t bus_garbage = 0;
    ctrl_test_servo_t servo[kServos + 1];
    std::deque<hal_imu_sample_t> imu;
    std::vector<uint8_t> flash = std::vector<uint8_t>(4u * kSector, 0xFF);
    bool flash_missing = false;
    uint32_t link_baud = 0; // the last hal_link_set_baud() accepted, 0: never called
    bool flash_touched = false; ///< erased, programmed or handed out since the last snapshot restore
};

Port &port()
{
    static Port p;
    return p;
}

Port *snapshots()
{
    static Port saved[2];
    return saved;
}

/* ---- Protocol 2.0 codec ---------------------------------------------------- */

uint16_t crc16(uint16_t crc, const uint8_t *d, size_t n)
{
    // CRC-16/UMTS: poly 0x8005, MSB first, init 0, no reflection, no xor-out.
    for (size_t i = 0; i < n; i++) {
        crc ^= (uint16_t)(d[i] << 8);
        for (int b = 0; b < 8; b++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x8005u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

/* The status packet into @p pkt (its old content dropped). The caller keeps
 * one buffer: a 12-servo sync read makes 12 of these a tick, and the ctrl
 * fuzz target spent a tenth of its time allocating the vectors this was. */
void status_packet(std::vector<uint8_t> &pkt, uint8_t id, uint8_t error, const uint8_t *params, size_t n)
{
    pkt.assign({0xFF, 0xFF, 0xFD, 0x00, id, 0u, 0u, kStatus, error});
    for (size_t i = 0; i < n; i++) {
        pkt.push_back(params[i]);
        size_t k = pkt.size();
        // Stuff the body only (it starts at the instruction byte, index 7).
        if (k >= 7u + 3u && pkt[k - 3] == 0xFF && pkt[k - 2] == 0xFF && pkt[k - 1] == 0xFD) {
            pkt.push_back(0xFD);
        }
    }
    size_t len = pkt.size() - 7u + 2u;
    pkt[5] = (uint8_t)(len & 0xFF);
    pkt[6] = (uint8_t)(len >> 8);
    uint16_t crc = crc16(0, pkt.data(), pkt.size());
    pkt.push_back((uint8_t)(crc & 0xFF));
    pkt.push_back((uint8_t)(crc >> 8));
}

/* Parse the instruction packets of one write; bytes that are not one are counted. */
std::vector<ctrl_test_packet_t> parse_instructions(const uint8_t *d, size_t n, size_t *garbage)
{
    std::vector<ctrl_test_packet_t> out;
    size_t i = 0;
    while (i < n) {
        if (i + 10 > n || d[i] != 0xFF || d[i + 1] != 0xFF || d[i + 2] != 0xFD || d[i + 3] != 0x00) {
            (*garbage)++;
            i++;
            continue;
        }
        size_t len = (size_t)(d[i + 5] | (d[i + 6] << 8));
        size_t total = 7 + len;
        if (len < 3 || i + total > n ||
            crc16(0, d + i, total - 2) != (uint16_t)(d[i + total - 2] | (d[i + total - 1] << 8))) {
            (*garbage)++;
            i++;
            continue;
        }
        ctrl_test_packet_t p{d[i + 4], d[i + 7], {}};
        const uint8_t *body = d + i + 8;
        const size_t body_len = total - 10;
        p.params.reserve(body_len);
        for (size_t k = 0; k < body_len; k++) {
            // Unstuff: FF FF FD FD -> FF FF FD.
            if (k >= 3 && body[k] == 0xFD && body[k - 1] == 0xFD && body[k - 2] == 0xFF && body[k - 3] == 0xFF) {
                continue;
            }
            p.params.push_back(body[k]);
        }
        out.push_back(std::move(p));
        i += total;
    }
    return out;
}

/* ---- the servos --------------------------------------------------------------- */

void servo_power_on(ctrl_test_servo_t &s, unsigned id)
{
    std::memset(s.mem, 0, sizeof s.mem);
    s.mem[2] = 29;  // firmware version
    s.mem[3] = (uint8_t)id;
    s.mem[4] = 3;   // 1 Mbps
    s.mem[5] = 250; // return delay 500 us
    s.mem[17] = 2;  // status return level: answer everything
    s.mem[18] = 3;  // shutdown: overload | overheating
    s.mem[37] = 0x00; // present position 512 (centre)
    s.mem[38] = 0x02;
    s.mem[30] = s.mem[37];
    s.mem[31] = s.mem[38];
}

void sense(ctrl_test_servo_t &s)
{
    // The joint follows the goal at once while the torque is on.
    if (s.torque() && !s.stuck) {
        s.mem[37] = s.mem[30];
        s.mem[38] = s.mem[31];
    }
    s.mem[0] = (uint8_t)(s.model & 0xFF);
    s.mem[1] = (uint8_t)(s.model >> 8);
    s.mem[46] = s.temperature;
    s.mem[50] = s.hw_error;
}

ctrl_test_servo_t *listening(unsigned id)
{
    if (id < 1 || id > kServos || !port().servo[id].on_bus) {
        return nullptr;
    }
    return &port().servo[id];
}

void reply(ctrl_test_servo_t &s, unsigned id, uint8_t errnum, const uint8_t *params, size_t n)
{
    if (s.no_reply) {
        return;
    }
    uint8_t error = (uint8_t)(errnum | (s.hw_error != 0 ? kAlert : 0u));
    static std::vector<uint8_t> pkt;
    status_packet(pkt, (uint8_t)id, error, params, n);
    if (s.garbled) {
        pkt.back() ^= 0x5Au; // noise on the wire: the CRC no longer matches
    }
    port().bus_reply.insert(port().bus_reply.end(), pkt.begin(), pkt.end());
}

uint8_t write_table(ctrl_test_servo_t &s, uint16_t addr, const uint8_t *data, size_t n)
{
    if (addr + n > sizeof s.mem || addr < 3) {
        return kErrAccess;
    }
    if (addr < 24 && s.torque()) {
        return kErrAccess; // EEPROM only with torque off
    }
    std::memcpy(s.mem + addr, data, n);
    sense(s);
    return 0;
}

uint16_t u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

void execute_broadcast(const ctrl_test_packet_t &pkt)
{
    const uint8_t *p = pkt.params.data();
    size_t n = pkt.params.size();
    if (pkt.inst == kWrite && n >= 3) {
        for (unsigned id = 1; id <= kServos; id++) {
            if (ctrl_test_servo_t *s = listening(id)) {
                (void)write_table(*s, u16(p), p + 2, n - 2);
            }
        }
    } else if (pkt.inst == kSyncWrite && n >= 4) {
        uint16_t addr = u16(p), len = u16(p + 2);
        for (size_t i = 4; len > 0 && i + 1 + len <= n; i += 1u + len) {
            if (ctrl_test_servo_t *s = listening(p[i])) {
                (void)write_table(*s, addr, p + i + 1, len);
            }
        }
    } else if (pkt.inst == kSyncRead && n >= 5) {
        uint16_t addr = u16(p), len = u16(p + 2);
        for (size_t i = 4; i < n; i++) {
            ctrl_test_servo_t *s = listening(p[i]);
            if (s == nullptr || s->no_reply) {
                return; // the chain breaks at the first silent servo
            }
            sense(*s);
            if (addr + len > sizeof s->mem) {
                reply(*s, p[i], kErrAccess, nullptr, 0);
            } else {
                reply(*s, p[i], 0, s->mem + addr, len);
            }
        }
    }
}

void execute(const ctrl_test_packet_t &pkt)
{
    if (pkt.id == kBroadcast) {
        execute_broadcast(pkt);
        return;
    }
    ctrl_test_servo_t *s = listening(pkt.id);
    if (s == nullptr) {
        return;
    }
    sense(*s);
    const uint8_t *p = pkt.params.data();
    size_t n = pkt.params.size();
    switch (pkt.inst) {
    case kPing: reply(*s, pkt.id, 0, s->mem, 3); break;
    case kRead:
        if (n == 4 && u16(p) + u16(p + 2) <= sizeof s->mem) {
            reply(*s, pkt.id, 0, s->mem + u16(p), u16(p + 2));
        } else {
            reply(*s, pkt.id, kErrAccess, nullptr, 0);
        }
        break;
    case kWrite: reply(*s, pkt.id, n >= 3 ? write_table(*s, u16(p), p + 2, n - 2) : (uint8_t)kErrDataLength, nullptr, 0); break;
    default: reply(*s, pkt.id, kErrInstruction, nullptr, 0); break;
    }
}

/* ---- a NOR flash in RAM: erase sets 0xFF, a program only clears bits ------------ */

bool flash_range(uint32_t addr, size_t len)
{
    return addr >= kBase && (size_t)(addr - kBase) + len <= port().flash.size();
}

ciqr_err_t flash_read(void *, uint32_t addr, void *buf, size_t len)
{
    if (!flash_range(addr, len)) {
        return CIQR_ERR_RANGE;
    }
    std::memcpy(buf, port().flash.data() + (addr - kBase), len);
    return CIQR_OK;
}

ciqr_err_t flash_erase(void *, uint32_t addr)
{
    if (!flash_range(addr, kSector) || (addr - kBase) % kSector != 0) {
        return CIQR_ERR_ARG;
    }
    port().flash_touched = true;
    std::memset(port().flash.data() + (addr - kBase), 0xFF, kSector);
    return CIQR_OK;
}

ciqr_err_t flash_program(void *, uint32_t addr, const void *data, size_t len)
{
    if (!flash_range(addr, len)) {
        return CIQR_ERR_RANGE;
    }
    if ((addr - kBase) % kProgramSize != 0 || len % kProgramSize != 0) {
        return CIQR_ERR_ARG;
    }
    port().flash_touched = true;
    uint8_t *dst = port().flash.data() + (addr - kBase);
    const uint8_t *src = static_cast<const uint8_t *>(data);
    for (size_t i = 0; i < len; i++) {
        if ((dst[i] & src[i]) != src[i]) {
            return CIQR_ERR_FLASH; // a 1 over a 0 needs an erase
        }
    }
    for (size_t i = 0; i < len; i++) {
        dst[i] &= src[i];
    }
    return CIQR_OK;
}

} // namespace

/* ---- test helpers ------------------------------------------------------------- */

uint32_t ctrl_test_link_baud() { return port().link_baud; }

void ctrl_test_reset(bool lockstep, bool keep_flash)
{
    Port &P = port();
    std::vector<uint8_t> flash = keep_flash ? P.flash : std::vector<uint8_t>(4u * kSector, 0xFF);
    P = Port();
    P.flash = flash;
    P.lockstep = lockstep;
    for (unsigned id = 1; id <= kServos; id++) {
        servo_power_on(P.servo[id], id);
        sense(P.servo[id]);
    }
}

/* Which snapshot the flash last came from, while untouched since (-1: none). */
static int s_flash_from = -1;

void ctrl_test_port_save(unsigned slot)
{
    snapshots()[slot % 2u] = port();
    snapshots()[slot % 2u].flash_touched = false;
    s_flash_from = -1;
}

/* The flash (64 KB) is copied only when it may differ from the snapshot's:
 * copying it every time was two thirds of a fuzz input's work. */
void ctrl_test_port_restore(unsigned slot)
{
    Port &P = port(), &S = snapshots()[slot % 2u];
    const bool same_flash = !P.flash_touched && s_flash_from == (int)(slot % 2u);
    std::vector<uint8_t> flash;
    flash.swap(P.flash);
    std::vector<uint8_t> saved_flash;
    saved_flash.swap(S.flash);
    P = S; /* everything but the flash */
    S.flash.swap(saved_flash);
    if (!same_flash) {
        flash = S.flash;
    }
    P.flash.swap(flash);
    P.flash_touched = false;
    s_flash_from = (int)(slot % 2u);
}

ctrl_test_servo_t &ctrl_test_servo(unsigned id) { return port().servo[id <= kServos ? id : 0]; }
void ctrl_test_set_time_us(uint32_t t) { port().time_us = t; }
void ctrl_test_set_flash_missing(bool missing) { port().flash_missing = missing; }
std::vector<uint8_t> &ctrl_test_flash()
{
    port().flash_touched = true;
    return port().flash;
}
void ctrl_test_set_link_capacity(size_t bytes) { port().link_capacity = bytes; }
void ctrl_test_push_imu(const hal_imu_sample_t &s) { port().imu.push_back(s); }

void ctrl_test_link_push(const std::vector<uint8_t> &bytes)
{
    port().link_in.insert(port().link_in.end(), bytes.begin(), bytes.end());
}

std::vector<uint8_t> ctrl_test_link_take()
{
    std::vector<uint8_t> out;
    out.swap(port().link_out);
    return out;
}

std::vector<ctrl_test_packet_t> ctrl_test_bus_take()
{
    std::vector<ctrl_test_packet_t> out;
    out.swap(port().bus_log);
    return out;
}

size_t ctrl_test_bus_garbage() { return port().bus_garbage; }

/* ---- hal.h -------------------------------------------------------------------- */

extern "C" {

void hal_init(void) {}
const char *hal_board_name(void) { return "ctrl_test"; }
hal_reset_reason_t hal_reset_reason(void) { return HAL_RESET_POWER_ON; }
uint32_t hal_fault_detail(void) { return 0; }
uint32_t hal_board_flags(void) { return port().lockstep ? HAL_FLAG_LOCKSTEP : 0u; }
void hal_reboot(void) {}
uint32_t hal_time_us(void) { return port().time_us; }

ciqr_err_t hal_time_advance(uint32_t us)
{
    if (!port().lockstep) {
        return CIQR_ERR_STATE;
    }
    port().time_us += us;
    return CIQR_OK;
}

size_t hal_link_read(uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && !port().link_in.empty()) {
        buf[n++] = port().link_in.front();
        port().link_in.pop_front();
    }
    return n;
}

size_t hal_link_write(const uint8_t *data, size_t len)
{
    Port &P = port();
    size_t n = len < P.link_capacity ? len : P.link_capacity;
    P.link_out.insert(P.link_out.end(), data, data + n);
    if (P.link_capacity != SIZE_MAX) {
        P.link_capacity -= n;
    }
    return n;
}

ciqr_err_t hal_bus_set_baud(uint32_t baud) { return baud == 1000000u ? CIQR_OK : CIQR_ERR_RANGE; }

// A UART that makes the rates the boards' USARTs make from their clocks.
ciqr_err_t hal_link_set_baud(uint32_t baud)
{
    if (baud != 115200u && baud != 1000000u && baud != 2000000u && baud != 460800u && baud != 921600u) {
        return CIQR_ERR_RANGE;
    }
    port().link_baud = baud;
    return CIQR_OK;
}

void hal_bus_write(const uint8_t *data, size_t len)
{
    Port &P = port();
    P.bus_reply.clear(); // bytes from before the request are not its reply
    for (auto &pkt : parse_instructions(data, len, &P.bus_garbage)) {
        execute(pkt);
        P.bus_log.push_back(std::move(pkt));
    }
}

size_t hal_bus_read(uint8_t *buf, size_t cap, uint32_t idle_timeout_us)
{
    (void)idle_timeout_us;
    std::deque<uint8_t> &reply = port().bus_reply;
    size_t n = reply.size() < cap ? reply.size() : cap;
    std::copy(reply.begin(), reply.begin() + (std::ptrdiff_t)n, buf);
    reply.erase(reply.begin(), reply.begin() + (std::ptrdiff_t)n);
    return n;
}

ciqr_err_t hal_imu_read(hal_imu_sample_t *out)
{
    if (port().imu.empty()) {
        return CIQR_ERR_EMPTY;
    }
    *out = port().imu.front();
    port().imu.pop_front();
    return CIQR_OK;
}

ciqr_err_t hal_store_location(hal_store_id_t id, store_flash_t *flash, flash_area_t *area)
{
    if (port().flash_missing) {
        return CIQR_ERR_FLASH;
    }
    if (id != HAL_STORE_PARAMS && id != HAL_STORE_QTABLE) {
        return CIQR_ERR_ARG;
    }
    uint32_t first = id == HAL_STORE_PARAMS ? 0u : 2u;
    area->slot_addr[0] = kBase + first * kSector;
    area->slot_addr[1] = kBase + (first + 1u) * kSector;
    area->slot_size_bytes = kSector;
    flash->ctx = nullptr;
    flash->read = flash_read;
    flash->erase_sector = flash_erase;
    flash->program = flash_program;
    flash->program_size_bytes = kProgramSize;
    return CIQR_OK;
}

void hal_watchdog_start(uint32_t timeout_ms) { (void)timeout_ms; }
void hal_watchdog_kick(void) {}

} // extern "C"
