// Sync read transactions (collecting N answers, matching IDs, reporting the
// silent ones) and the per-tick sync write of goal positions.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "vectors.hpp"

extern "C" {
#include "dxl.h"
}

namespace {

using Bytes = std::vector<uint8_t>;

Bytes status(uint8_t id, uint8_t error, const Bytes &params)
{
    uint8_t buf[DXL_STATUS_SIZE_MAX(64)];
    const dxl_encoded_t r = dxl_encode_status(buf, sizeof buf, id, error, params.data(), params.size());
    EXPECT_EQ(r.err, CIQR_OK);
    return Bytes(buf, buf + r.len);
}

Bytes cat(const std::vector<Bytes> &parts)
{
    Bytes out;
    for (const auto &p : parts) {
        out.insert(out.end(), p.begin(), p.end());
    }
    return out;
}

// XL-320 block from Present Position(37) to Hardware Error Status(50): 14 bytes.
constexpr uint16_t kBlockAddress = 37;
constexpr uint16_t kBlockLength = 14;

Bytes xl320_block(uint16_t position, uint16_t speed, uint8_t voltage, uint8_t temperature, uint8_t hw_error)
{
    Bytes b(kBlockLength, 0);
    b[0] = static_cast<uint8_t>(position & 0xFF);  // 37
    b[1] = static_cast<uint8_t>(position >> 8);
    b[2] = static_cast<uint8_t>(speed & 0xFF);  // 39
    b[3] = static_cast<uint8_t>(speed >> 8);
    b[45 - 37] = voltage;
    b[46 - 37] = temperature;
    b[50 - 37] = hw_error;
    return b;
}

// The same line through the fast path (a: dxl_sync_read_feed) and through the
// plain parser loop with dxl_sync_read_accept (b), @p chunk bytes at a time.
void feed_both(dxl_sync_read_t &a, dxl_parser_t &pa, dxl_sync_read_t &b, dxl_parser_t &pb, const Bytes &line,
               size_t chunk)
{
    for (size_t off = 0; off < line.size(); off += chunk) {
        const size_t n = std::min(chunk, line.size() - off);
        ASSERT_EQ(dxl_sync_read_feed(&a, &pa, line.data() + off, n), CIQR_OK);
        size_t used = 0, done = 0;
        dxl_packet_t pkt;
        while (dxl_parser_feed(&pb, line.data() + off + done, n - done, &used, &pkt) == CIQR_OK) {
            done += used;
            (void)dxl_sync_read_accept(&b, &pkt);
        }
    }
}

// Both ends of the line finished, and the two reads the same: verdict, masks,
// every answered error, every valid row of @p length bytes, parser counters.
void expect_same_reads(dxl_sync_read_t &a, dxl_parser_t &pa, dxl_sync_read_t &b, dxl_parser_t &pb, size_t n_ids,
                       uint16_t length)
{
    const ciqr_err_t fa = dxl_sync_read_finish(&a, &pa);
    dxl_packet_t pkt;
    while (dxl_parser_flush(&pb, &pkt) == CIQR_OK) {
        (void)dxl_sync_read_accept(&b, &pkt);
    }
    EXPECT_EQ(fa == CIQR_OK, dxl_sync_read_missing(&b) == 0u);
    EXPECT_EQ(a.answered, b.answered);
    EXPECT_EQ(a.valid, b.valid);
    EXPECT_EQ(a.alerts, b.alerts);
    EXPECT_EQ(a.next, b.next);
    EXPECT_EQ(a.unexpected, b.unexpected);
    for (size_t k = 0; k < n_ids; k++) {
        if ((a.answered >> k) & 1u) {
            EXPECT_EQ(a.error[k], b.error[k]) << k;
        }
        if ((a.valid >> k) & 1u) {
            EXPECT_EQ(Bytes(a.data[k], a.data[k] + length), Bytes(b.data[k], b.data[k] + length)) << k;
        }
    }
    const dxl_parser_stats_t sa = dxl_parser_get_stats(&pa), sb = dxl_parser_get_stats(&pb);
    EXPECT_EQ(sa.rx_bytes, sb.rx_bytes);
    EXPECT_EQ(sa.packets, sb.packets);
    EXPECT_EQ(sa.crc_errors, sb.crc_errors);
    EXPECT_EQ(sa.dropped_bytes, sb.dropped_bytes);
    EXPECT_EQ(sa.format_errors, sb.format_errors);
    EXPECT_EQ(sa.stuffing_errors, sb.stuffing_errors);
    EXPECT_EQ(sa.skipped, sb.skipped);
    EXPECT_EQ(sa.truncated, sb.truncated);
    EXPECT_EQ(sa.overflows, sb.overflows);
}

class DxlSyncTransaction : public ::testing::Test {
protected:
    void SetUp() override
    {
        for (uint8_t id = 1; id <= 12; id++) {
            ids_.push_back(id);
        }
        ASSERT_EQ(dxl_sync_read_init(&sr_, kBlockAddress, kBlockLength, ids_.data(), ids_.size()), CIQR_OK);
        ASSERT_EQ(dxl_parser_init(&parser_, nullptr, rx_, sizeof rx_), CIQR_OK);
    }

    Bytes request()
    {
        uint8_t buf[DXL_SYNC_READ_SIZE_MAX(12)];
        const dxl_encoded_t r = dxl_sync_read_encode(&sr_, buf, sizeof buf);
        EXPECT_EQ(r.err, CIQR_OK);
        return Bytes(buf, buf + r.len);
    }

    // What the line carries: our echo, then each servo's answer.
    Bytes line(const std::vector<uint8_t> &answering)
    {
        std::vector<Bytes> parts = {request()};
        for (uint8_t id : answering) {
            parts.push_back(status(id, 0, xl320_block(static_cast<uint16_t>(100 * id), 0, 74, 30, 0)));
        }
        return cat(parts);
    }

    ciqr_err_t run(const Bytes &bytes, size_t chunk = SIZE_MAX)
    {
        dxl_sync_read_restart(&sr_);
        for (size_t off = 0; off < bytes.size(); off += chunk) {
            const size_t n = std::min(chunk, bytes.size() - off);
            EXPECT_EQ(dxl_sync_read_feed(&sr_, &parser_, bytes.data() + off, n), CIQR_OK);
        }
        return dxl_sync_read_finish(&sr_, &parser_);
    }

    std::vector<uint8_t> missing()
    {
        uint8_t out[DXL_SYNC_IDS_MAX];
        const size_t n = dxl_sync_read_missing_ids(&sr_, out, sizeof out);
        return std::vector<uint8_t>(out, out + std::min(n, sizeof out));
    }

    std::vector<uint8_t> ids_;
    dxl_sync_read_t sr_{};
    uint8_t rx_[DXL_RX_BUFFER_SIZE(80)]{};
    dxl_parser_t parser_{};
};

TEST(DxlSync, EmanualSyncReadRequestAndAnswersDecodeToThePrintedPositions)
{
    const auto v = ciqr_test::load_vectors("dxl.json");
    const uint8_t ids[2] = {1, 2};
    dxl_sync_read_t sr;
    ASSERT_EQ(dxl_sync_read_init(&sr, 132, 4, ids, 2), CIQR_OK);
    uint8_t buf[64];
    const dxl_encoded_t r = dxl_sync_read_encode(&sr, buf, sizeof buf);
    ASSERT_EQ(r.err, CIQR_OK);
    EXPECT_EQ(Bytes(buf, buf + r.len), ciqr_test::hex_bytes("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"));

    // e-manual: ID 1 answers 166, ID 2 answers 2079 (same bytes as the Read example for ID 1).
    const Bytes answers = cat({ciqr_test::hex_bytes(v["statuses"][2]["packet"]),
                               ciqr_test::hex_bytes(v["statuses"][3]["packet"])});
    uint8_t rx[64];
    dxl_parser_t p;
    ASSERT_EQ(dxl_parser_init(&p, nullptr, rx, sizeof rx), CIQR_OK);
    ASSERT_EQ(dxl_sync_read_feed(&sr, &p, answers.data(), answers.size()), CIQR_OK);
    ASSERT_EQ(dxl_sync_read_finish(&sr, &p), CIQR_OK);
    const dxl_item_t *pos = dxl_model_item(&dxl_model_xm430_w350, DXL_ITEM_PRESENT_POSITION);
    int32_t value = 0;
    ASSERT_EQ(dxl_sync_read_item(&sr, 1, pos, &value), CIQR_OK);
    EXPECT_EQ(value, 166);
    ASSERT_EQ(dxl_sync_read_item(&sr, 2, pos, &value), CIQR_OK);
    EXPECT_EQ(value, 2079);
}

TEST_F(DxlSyncTransaction, CollectsTwelveAnswersAfterOurEchoInAnyChunking)
{
    const Bytes bytes = line(ids_);
    for (size_t chunk : {size_t(1), size_t(7), size_t(64), SIZE_MAX}) {
        ASSERT_EQ(run(bytes, chunk), CIQR_OK) << chunk;
        EXPECT_EQ(dxl_sync_read_missing(&sr_), 0u);
        EXPECT_TRUE(missing().empty());
        const dxl_item_t *pos = dxl_model_item(&dxl_model_xl320, DXL_ITEM_PRESENT_POSITION);
        const dxl_item_t *volt = dxl_model_item(&dxl_model_xl320, DXL_ITEM_PRESENT_VOLTAGE);
        for (uint8_t id : ids_) {
            int32_t v = 0;
            ASSERT_EQ(dxl_sync_read_item(&sr_, id, pos, &v), CIQR_OK);
            EXPECT_EQ(v, 100 * id);
            ASSERT_EQ(dxl_sync_read_item(&sr_, id, volt, &v), CIQR_OK);
            EXPECT_EQ(v, 74);
        }
    }
}

TEST_F(DxlSyncTransaction, ReportsTheServosThatDidNotAnswer)
{
    const Bytes bytes = line({1, 2, 3, 4, 6, 7, 8, 10, 11, 12});
    EXPECT_EQ(run(bytes), CIQR_ERR_TIMEOUT);
    EXPECT_EQ(missing(), std::vector<uint8_t>({5, 9}));
    uint8_t err = 0;
    EXPECT_EQ(dxl_sync_read_error(&sr_, 5, &err), CIQR_ERR_NOT_FOUND);
    EXPECT_EQ(dxl_sync_read_missing(&sr_), (1u << 4) | (1u << 8));
    const uint8_t *data = nullptr;
    EXPECT_EQ(dxl_sync_read_data(&sr_, 5, &data), CIQR_ERR_NOT_FOUND);
    ASSERT_EQ(dxl_sync_read_data(&sr_, 6, &data), CIQR_OK);
    EXPECT_EQ(data[0] | (data[1] << 8), 600);
}

TEST_F(DxlSyncTransaction, AServoWhoseAnswerIsCorruptedCountsAsMissingAndTheOthersStillArrive)
{
    Bytes bytes = line(ids_);
    const size_t echo = request().size();
    const size_t answer = status(1, 0, xl320_block(0, 0, 0, 0, 0)).size();
    bytes[echo + 6 * answer + 12] ^= 0x08;  // inside the answer of ID 7
    EXPECT_EQ(run(bytes), CIQR_ERR_TIMEOUT);
    EXPECT_EQ(missing(), std::vector<uint8_t>({7}));
    EXPECT_EQ(dxl_parser_get_stats(&parser_).crc_errors, 1u);
}

TEST_F(DxlSyncTransaction, RecordsErrorAnswersAndAlertsSeparately)
{
    std::vector<Bytes> parts = {request()};
    for (uint8_t id : ids_) {
        if (id == 3) {
            parts.push_back(status(3, DXL_ERRNUM_ACCESS, {}));  // no data with an error number
        } else if (id == 4) {
            // Alert alone still carries the data: overheating on an XL-320.
            parts.push_back(status(4, DXL_ERROR_ALERT, xl320_block(400, 0, 74, 71, 0x02)));
        } else {
            parts.push_back(status(id, 0, xl320_block(static_cast<uint16_t>(100 * id), 0, 74, 30, 0)));
        }
    }
    EXPECT_EQ(run(cat(parts)), CIQR_ERR_DEVICE);
    EXPECT_EQ(missing(), std::vector<uint8_t>({3}));
    EXPECT_EQ(dxl_sync_read_alerts(&sr_), 1u << 3);
    uint8_t err = 0;
    ASSERT_EQ(dxl_sync_read_error(&sr_, 3, &err), CIQR_OK);
    EXPECT_EQ(err, DXL_ERRNUM_ACCESS);
    ASSERT_EQ(dxl_sync_read_error(&sr_, 4, &err), CIQR_OK);
    EXPECT_EQ(err, DXL_ERROR_ALERT);
    ASSERT_EQ(dxl_sync_read_error(&sr_, 5, &err), CIQR_OK);
    EXPECT_EQ(err, 0);
    int32_t hw = 0;
    ASSERT_EQ(dxl_sync_read_item(&sr_, 4, dxl_model_item(&dxl_model_xl320, DXL_ITEM_HARDWARE_ERROR_STATUS), &hw),
              CIQR_OK);
    EXPECT_EQ(dxl_hw_error_decode(&dxl_model_xl320, static_cast<uint8_t>(hw)), DXL_HW_OVERHEATING);
}

TEST_F(DxlSyncTransaction, AcceptSaysWhatItDidWithEachPacket)
{
    dxl_sync_read_restart(&sr_);
    const Bytes good = status(2, 0, xl320_block(1, 2, 3, 4, 0));
    const Bytes stranger = status(42, 0, xl320_block(1, 2, 3, 4, 0));
    const Bytes short_answer = status(5, 0, {1, 2});
    const Bytes error_answer = status(6, DXL_ERRNUM_DATA_RANGE, {});
    const Bytes echo = request();
    const std::vector<std::pair<Bytes, ciqr_err_t>> cases = {
        {good, CIQR_OK},           {stranger, CIQR_ERR_NOT_FOUND},     {short_answer, CIQR_ERR_FORMAT},
        {echo, CIQR_ERR_TYPE},     {error_answer, CIQR_ERR_DEVICE},
    };
    for (const auto &c : cases) {
        dxl_packet_t pkt;
        size_t used;
        ASSERT_EQ(dxl_parser_feed(&parser_, c.first.data(), c.first.size(), &used, &pkt), CIQR_OK);
        EXPECT_EQ(dxl_sync_read_accept(&sr_, &pkt), c.second);
    }
    EXPECT_EQ(sr_.unexpected, 1u);
    EXPECT_EQ(dxl_sync_read_accept(nullptr, nullptr), CIQR_ERR_ARG);
}

TEST_F(DxlSyncTransaction, AnswersOutOfOrderAreStillMatchedById)
{
    std::vector<uint8_t> order = {12, 1, 11, 2, 10, 3, 9, 4, 8, 5, 7, 6};
    EXPECT_EQ(run(line(order)), CIQR_OK);
    int32_t v = 0;
    ASSERT_EQ(dxl_sync_read_item(&sr_, 11, dxl_model_item(&dxl_model_xl320, DXL_ITEM_PRESENT_POSITION), &v), CIQR_OK);
    EXPECT_EQ(v, 1100);
}

TEST_F(DxlSyncTransaction, RestartForgetsThePreviousTick)
{
    ASSERT_EQ(run(line(ids_)), CIQR_OK);
    EXPECT_EQ(run(line({})), CIQR_ERR_TIMEOUT);
    EXPECT_EQ(missing().size(), 12u);
}

TEST_F(DxlSyncTransaction, ItemOutsideTheBlockReadIsARangeError)
{
    ASSERT_EQ(run(line(ids_)), CIQR_OK);
    int32_t v = 0;
    EXPECT_EQ(dxl_sync_read_item(&sr_, 1, dxl_model_item(&dxl_model_xl320, DXL_ITEM_GOAL_POSITION), &v),
              CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_sync_read_item(&sr_, 99, dxl_model_item(&dxl_model_xl320, DXL_ITEM_PRESENT_POSITION), &v),
              CIQR_ERR_NOT_FOUND);
    EXPECT_EQ(dxl_sync_read_item(&sr_, 1, nullptr, &v), CIQR_ERR_ARG);
}

// dxl_sync_read_feed() takes the answers it expects next without the parser's
// general search (take_expected in dxl_sync.c). That shortcut must be
// invisible: the same masks, errors, data and parser stats as the plain
// dxl_parser_feed() + dxl_sync_read_accept() loop it replaces, on healthy
// lines and on every kind of trouble, in any chunking.
TEST(DxlSync, FeedMatchesThePlainParserLoopOnRandomLines)
{
    uint32_t rng = 12345u;
    auto next = [&rng](uint32_t n) {
        rng = rng * 1664525u + 1013904223u;
        return (rng >> 8) % n;
    };
    const std::vector<uint8_t> ids = {3, 1, 2, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    for (int trial = 0; trial < 3000; trial++) {
        dxl_sync_read_t a{}, b{};
        ASSERT_EQ(dxl_sync_read_init(&a, kBlockAddress, kBlockLength, ids.data(), ids.size()), CIQR_OK);
        ASSERT_EQ(dxl_sync_read_init(&b, kBlockAddress, kBlockLength, ids.data(), ids.size()), CIQR_OK);
        dxl_parser_settings_t ps = dxl_parser_settings_default;
        if (trial % 2 == 0) {
            ps.accept = DXL_ACCEPT_STATUS; // as the firmware runs it: its own echo is not an answer
        }
        uint8_t rx_a[DXL_RX_BUFFER_SIZE(kBlockLength)], rx_b[DXL_RX_BUFFER_SIZE(kBlockLength)];
        dxl_parser_t pa{}, pb{};
        ASSERT_EQ(dxl_parser_init(&pa, &ps, rx_a, sizeof rx_a), CIQR_OK);
        ASSERT_EQ(dxl_parser_init(&pb, &ps, rx_b, sizeof rx_b), CIQR_OK);

        std::vector<Bytes> parts;
        if (next(2) == 0u) {
            uint8_t buf[DXL_SYNC_READ_SIZE_MAX(12)];
            const dxl_encoded_t r = dxl_sync_read_encode(&a, buf, sizeof buf);
            parts.emplace_back(buf, buf + r.len); // our echo
        }
        for (size_t k = 0; k < ids.size(); k++) {
            Bytes block = xl320_block(static_cast<uint16_t>(next(1024)), static_cast<uint16_t>(next(2048)), 74,
                                      30, 0);
            const uint8_t id = next(8) == 0u ? static_cast<uint8_t>(1u + next(14)) : ids[k]; // out of turn, or a stranger
            uint8_t error = 0;
            switch (next(12)) {
            case 0:
                continue; // silent
            case 1:
                error = 0x80; // alert, data still read
                break;
            case 2:
                error = 0x01; // an error number: no data
                break;
            case 3:
                block[4] = 0xFF; // FF FF FD in the data: stuffed on the wire
                block[5] = 0xFF;
                block[6] = 0xFD;
                break;
            case 4:
                block.resize(kBlockLength - 1); // a short answer
                break;
            default:
                break;
            }
            Bytes pkt = status(id, error, block);
            switch (next(14)) {
            case 0:
                pkt[pkt.size() - 1] ^= 0x5A; // bad CRC
                break;
            case 1:
                pkt.resize(next(static_cast<uint32_t>(pkt.size()))); // cut short
                break;
            case 2:
                pkt.insert(pkt.begin(), static_cast<uint8_t>(next(256))); // a noise byte before it
                break;
            default:
                break;
            }
            parts.push_back(pkt);
        }
        const Bytes line_bytes = cat(parts);
        const size_t chunk = next(3) == 0u ? 1u + next(40) : line_bytes.size() + 1u;

        dxl_sync_read_restart(&a);
        dxl_sync_read_restart(&b);
        ASSERT_NO_FATAL_FAILURE(feed_both(a, pa, b, pb, line_bytes, chunk));
        SCOPED_TRACE(trial);
        expect_same_reads(a, pa, b, pb, ids.size(), kBlockLength);
        if (HasFailure()) {
            break;
        }
    }
}

TEST(DxlSync, InitRejectsRequestsItCannotHold)
{
    dxl_sync_read_t sr;
    uint8_t many[DXL_SYNC_IDS_MAX + 1];
    for (size_t i = 0; i < sizeof many; i++) {
        many[i] = static_cast<uint8_t>(i + 1);
    }
    const uint8_t dup[2] = {4, 4};
    const uint8_t broadcast[1] = {DXL_BROADCAST_ID};
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, 4, many, sizeof many), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, DXL_SYNC_DATA_MAX + 1, many, 2), CIQR_ERR_RANGE);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, 4, dup, 2), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, 4, broadcast, 1), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, 0, many, 2), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0xFFFF, 2, many, 2), CIQR_ERR_ARG);
    EXPECT_EQ(dxl_sync_read_init(&sr, 0, 4, many, DXL_SYNC_IDS_MAX), CIQR_OK);
}

// Init takes a rising list turned round (the tick's rotating poll order)
// without the general duplicate check; whatever the shortcut, it must say
// what a plain uniqueness-and-range check says: every rotation of rising
// lists, the same with one ID repeated or moved, IDs past 252, and seeded
// random lists of small IDs (many repeats).
// A rotating poll order: turning the request round by one is dxl_sync_read_init()
// of the turned list (the same request bytes, answers forgotten), and the
// request encoded with a CRC kept from before is byte for byte the one
// encoded afresh.
TEST(DxlSync, RotateIsInitOfTheTurnedListAndKnownCrcEncodesTheSameBytes)
{
    std::vector<uint8_t> ids = {4, 5, 6, 7, 8, 9, 10, 11, 12, 1, 2, 3};
    dxl_sync_read_t sr{};
    ASSERT_EQ(dxl_sync_read_init(&sr, kBlockAddress, kBlockLength, ids.data(), ids.size()), CIQR_OK);
    for (int turn = 0; turn < 30; turn++) {
        sr.answered = sr.valid = sr.alerts = 0x5u; // as a read would leave them
        sr.next = 3;
        dxl_sync_read_rotate(&sr);
        std::rotate(ids.begin(), ids.begin() + 1, ids.end());
        dxl_sync_read_t fresh{};
        ASSERT_EQ(dxl_sync_read_init(&fresh, kBlockAddress, kBlockLength, ids.data(), ids.size()), CIQR_OK);
        EXPECT_EQ(Bytes(sr.ids, sr.ids + sr.n_ids), ids);
        EXPECT_EQ(sr.n_ids, fresh.n_ids);
        EXPECT_EQ(sr.address, fresh.address);
        EXPECT_EQ(sr.length, fresh.length);
        EXPECT_EQ(sr.answered | sr.valid | sr.alerts | sr.next | sr.unexpected, 0u);
        uint8_t a[DXL_SYNC_READ_SIZE_MAX(12)], b[DXL_SYNC_READ_SIZE_MAX(12)];
        const dxl_encoded_t ea = dxl_sync_read_encode(&fresh, a, sizeof a);
        ASSERT_EQ(ea.err, CIQR_OK);
        ASSERT_EQ(ea.len, DXL_SYNC_READ_SIZE_PLAIN(12));
        const uint16_t crc = static_cast<uint16_t>(a[ea.len - 2] | (a[ea.len - 1] << 8));
        const dxl_encoded_t eb = dxl_sync_read_encode_known(&sr, b, sizeof b, crc);
        ASSERT_EQ(eb.err, CIQR_OK);
        EXPECT_EQ(Bytes(a, a + ea.len), Bytes(b, b + eb.len)) << turn;
        EXPECT_EQ(dxl_sync_read_encode_known(&sr, b, ea.len - 1, crc).err, CIQR_ERR_NO_SPACE);
    }
    dxl_sync_read_t one{};
    const uint8_t solo = 7;
    ASSERT_EQ(dxl_sync_read_init(&one, kBlockAddress, kBlockLength, &solo, 1), CIQR_OK);
    dxl_sync_read_rotate(&one);
    EXPECT_EQ(one.ids[0], 7);
    EXPECT_EQ(one.n_ids, 1);
    dxl_sync_read_rotate(nullptr); // ignored
    uint8_t buf[DXL_SYNC_READ_SIZE_MAX(12)];
    EXPECT_EQ(dxl_sync_read_encode_known(nullptr, buf, sizeof buf, 0).err, CIQR_ERR_ARG);
    EXPECT_EQ(dxl_sync_read_encode_known(&one, nullptr, sizeof buf, 0).err, CIQR_ERR_ARG);
}

TEST(DxlSync, InitAcceptsExactlyTheListsOfUniqueValidIds)
{
    auto expected = [](const std::vector<uint8_t> &ids) {
        bool seen[256] = {false};
        for (uint8_t id : ids) {
            if (id > DXL_ID_MAX || seen[id]) {
                return CIQR_ERR_ARG;
            }
            seen[id] = true;
        }
        return CIQR_OK;
    };
    std::vector<std::vector<uint8_t>> lists;
    for (const std::vector<uint8_t> &base : {std::vector<uint8_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12},
                                             std::vector<uint8_t>{3, 7, 8, 20, 250, 252},
                                             std::vector<uint8_t>{5, 6, 200, 253}, std::vector<uint8_t>{9}}) {
        for (size_t r = 0; r < base.size(); r++) {
            std::vector<uint8_t> rot(base.begin() + static_cast<long>(r), base.end());
            rot.insert(rot.end(), base.begin(), base.begin() + static_cast<long>(r));
            lists.push_back(rot);
            for (size_t k = 0; k < rot.size(); k++) {
                std::vector<uint8_t> v = rot;
                v.push_back(rot[k]); // a repeat at the end
                lists.push_back(v);
                v = rot;
                v[k] = rot[(k + 1) % rot.size()]; // a repeat in place
                lists.push_back(v);
                v = rot;
                v[k] = static_cast<uint8_t>(rot[k] + 1); // moved up: a repeat, a new ID or past 252
                lists.push_back(v);
            }
        }
    }
    uint32_t seed = 777u;
    for (int round = 0; round < 3000; round++) {
        std::vector<uint8_t> v(1 + round % 12);
        for (auto &id : v) {
            seed = seed * 1103515245u + 12345u;
            id = static_cast<uint8_t>((seed >> 16) % 16u);
        }
        lists.push_back(v);
    }
    size_t ok = 0;
    for (const auto &ids : lists) {
        dxl_sync_read_t sr;
        const ciqr_err_t want = expected(ids);
        ASSERT_EQ(dxl_sync_read_init(&sr, 37, 14, ids.data(), ids.size()), want) << ::testing::PrintToString(ids);
        ok += want == CIQR_OK;
    }
    EXPECT_GT(ok, 100u);
}

TEST(DxlSync, GoalPositionsOfTwelveXl320sInOneSyncWrite)
{
    uint8_t ids[12];
    int32_t goals[12];
    for (int i = 0; i < 12; i++) {
        ids[i] = static_cast<uint8_t>(i + 1);
        goals[i] = dxl_deg_to_ticks(&dxl_model_xl320, -55.0f + 10.0f * static_cast<float>(i));
    }
    uint8_t tx[DXL_SYNC_WRITE_SIZE_MAX(12, 2)];
    const dxl_item_t *goal = dxl_model_item(&dxl_model_xl320, DXL_ITEM_GOAL_POSITION);
    const dxl_encoded_t r = dxl_encode_sync_write_values(tx, sizeof tx, goal->address, goal->size, ids, goals, 12);
    ASSERT_EQ(r.err, CIQR_OK);
    // A servo emulator on the same line decodes it back.
    uint8_t rx[DXL_RX_BUFFER_SIZE(64)];
    dxl_parser_t p;
    ASSERT_EQ(dxl_parser_init(&p, nullptr, rx, sizeof rx), CIQR_OK);
    dxl_packet_t pkt;
    size_t used;
    ASSERT_EQ(dxl_parser_feed(&p, tx, r.len, &used, &pkt), CIQR_OK);
    EXPECT_EQ(pkt.id, DXL_BROADCAST_ID);
    EXPECT_EQ(pkt.instruction, DXL_INST_SYNC_WRITE);
    ASSERT_EQ(pkt.param_len, 4 + 12 * 3);
    EXPECT_EQ(pkt.params[0] | (pkt.params[1] << 8), 30);
    EXPECT_EQ(pkt.params[2] | (pkt.params[3] << 8), 2);
    for (int i = 0; i < 12; i++) {
        const uint8_t *slot = pkt.params + 4 + 3 * i;
        EXPECT_EQ(slot[0], i + 1);
        EXPECT_EQ(dxl_item_decode(goal, slot + 1), goals[i]);
    }
}

// The same shortcut at every block length the fast copy treats apart (under
// one word, one to two words, longer) and on blocks made mostly of 0xFD and
// 0xFF bytes: a lone FD, FF FD, FF FF FD (stuffed on the wire) at every
// place, which the word-wide FD search must hand to the exact check.
TEST(DxlSync, FeedMatchesThePlainParserLoopAtEveryBlockLengthOnFdRichData)
{
    uint32_t rng = 777u;
    auto next = [&rng](uint32_t n) {
        rng = rng * 1664525u + 1013904223u;
        return (rng >> 8) % n;
    };
    const std::vector<uint8_t> ids = {5, 6, 7, 1, 2, 3, 4};
    for (uint16_t length : {1, 2, 3, 7, 8, 9, 13, 14, 15, 16, 17, 23, 24, 32}) {
        for (int trial = 0; trial < 300; trial++) {
            SCOPED_TRACE(testing::Message() << "length " << length << " trial " << trial);
            dxl_sync_read_t a{}, b{};
            ASSERT_EQ(dxl_sync_read_init(&a, 100, length, ids.data(), ids.size()), CIQR_OK);
            ASSERT_EQ(dxl_sync_read_init(&b, 100, length, ids.data(), ids.size()), CIQR_OK);
            dxl_parser_settings_t ps = dxl_parser_settings_default;
            ps.accept = DXL_ACCEPT_STATUS;
            uint8_t rx_a[DXL_RX_BUFFER_SIZE(DXL_SYNC_DATA_MAX)], rx_b[DXL_RX_BUFFER_SIZE(DXL_SYNC_DATA_MAX)];
            dxl_parser_t pa{}, pb{};
            ASSERT_EQ(dxl_parser_init(&pa, &ps, rx_a, sizeof rx_a), CIQR_OK);
            ASSERT_EQ(dxl_parser_init(&pb, &ps, rx_b, sizeof rx_b), CIQR_OK);
            std::vector<Bytes> parts;
            for (size_t k = 0; k < ids.size(); k++) {
                Bytes block(length);
                for (auto &byte : block) {
                    const uint32_t pick = next(8);
                    byte = pick < 3u ? 0xFD : pick < 6u ? 0xFF : static_cast<uint8_t>(next(256));
                }
                const uint8_t error = next(6) == 0u ? static_cast<uint8_t>(next(256)) : 0u;
                const uint32_t shape = length >= 4u ? next(6) : 5u;
                const size_t at = next(length - 2u > 0u ? length - 2u : 1u);
                if (shape <= 1u) {
                    // One byte short, with FF FF FD in it: stuffed, it has the
                    // expected LEN on the wire, and is no valid answer.
                    block.resize(length - 1u);
                    block[at % (length - 3u)] = 0xFF;
                    block[at % (length - 3u) + 1u] = 0xFF;
                    block[at % (length - 3u) + 2u] = 0xFD;
                }
                Bytes pkt = status(ids[k], error, block);
                if (shape == 2u) {
                    // FF FF FD without its stuffing byte, the CRC right: a
                    // stuffing error, never data.
                    pkt[9 + at] = 0xFF;
                    pkt[9 + at + 1] = 0xFF;
                    pkt[9 + at + 2] = 0xFD;
                    const uint16_t crc = dxl_crc16(DXL_CRC_INIT, pkt.data(), pkt.size() - 2);
                    pkt[pkt.size() - 2] = static_cast<uint8_t>(crc & 0xFF);
                    pkt[pkt.size() - 1] = static_cast<uint8_t>(crc >> 8);
                }
                if (next(10) == 0u) {
                    pkt[pkt.size() - 2] ^= 0x01; // bad CRC
                }
                if (next(10) != 0u) {
                    parts.push_back(pkt); // else silent
                }
            }
            const Bytes line_bytes = cat(parts);
            const size_t chunk = next(3) == 0u ? 1u + next(30) : line_bytes.size() + 1u;
            ASSERT_NO_FATAL_FAILURE(feed_both(a, pa, b, pb, line_bytes, chunk));
            expect_same_reads(a, pa, b, pb, ids.size(), length);
            if (HasFailure()) {
                return;
            }
        }
    }
}

}  // namespace
