// Patched saves and partial reads (store_save_patched, store_read): the
// primitive the Q-table area's slotted record (ctrl's damage library) is
// written with, on the NOR emulation, power cuts included.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "store_rig.hpp"

namespace {

constexpr uint32_t kSector = 1024u;

using store_rig::Bytes;

// The Q-table area's geometry: 1 KB sectors erased in 128-byte steps.
struct Rig : store_rig::Rig {
    explicit Rig(uint32_t program_size = 4u, const Bytes *image = nullptr)
        : store_rig::Rig({kSector, 128u, program_size, false}, image)
    {
    }
};

Bytes pattern(size_t n, uint8_t salt)
{
    Bytes p(n);
    for (size_t i = 0; i < n; i++) {
        p[i] = static_cast<uint8_t>(salt + 7u * i + (i >> 3));
    }
    return p;
}

// What a patched save must produce (the documented rule, written out plainly).
Bytes expected_patch(const Bytes &old, size_t len, const std::vector<store_patch_t> &patches)
{
    Bytes out(len, STORE_PATCH_FILL_BYTE);
    for (size_t i = 0; i < len && i < old.size(); i++) {
        out[i] = old[i];
    }
    for (const auto &p : patches) {
        for (uint32_t i = 0; i < p.len; i++) {
            out[p.offset + i] = p.data != nullptr ? static_cast<const uint8_t *>(p.data)[i] : STORE_PATCH_FILL_BYTE;
        }
    }
    return out;
}

TEST(StorePatched, OnAnEmptyStoreUncoveredBytesAreTheFillByte)
{
    Rig rig;
    const Bytes a = pattern(40, 3);
    const std::vector<store_patch_t> patches = {{100u, a.data(), 40u}};
    ASSERT_EQ(store_save_patched(&rig.store, 300u, patches.data(), patches.size()), CIQR_OK);
    Bytes got;
    ASSERT_EQ(rig.load(got), CIQR_OK);
    EXPECT_EQ(got, expected_patch({}, 300u, patches));
    EXPECT_EQ(got[99], STORE_PATCH_FILL_BYTE);
    EXPECT_EQ(got[100], a[0]);
}

TEST(StorePatched, KeepsTheOldBytesOutsideThePatchesAndLaterPatchesWin)
{
    Rig rig;
    const Bytes old = pattern(500, 9);
    ASSERT_EQ(store_save(&rig.store, old.data(), old.size()), CIQR_OK);
    const Bytes a = pattern(64, 100);
    const Bytes b = pattern(16, 200);
    // a at 30..93, then a zero-fill over 40..49, then b over 80..95: in that order.
    const std::vector<store_patch_t> patches = {{30u, a.data(), 64u}, {40u, nullptr, 10u}, {80u, b.data(), 16u}};
    ASSERT_EQ(store_save_patched(&rig.store, 600u, patches.data(), patches.size()), CIQR_OK);
    rig.reboot();
    Bytes got;
    ASSERT_EQ(rig.load(got), CIQR_OK);
    EXPECT_EQ(got, expected_patch(old, 600u, patches));
    EXPECT_EQ(got[29], old[29]);
    EXPECT_EQ(got[45], 0u);
    EXPECT_EQ(got[85], b[5]);
    EXPECT_EQ(got[499], old[499]);
    EXPECT_EQ(got[550], STORE_PATCH_FILL_BYTE); // grown past the old record

    // Cut shorter: the tail of the old record goes.
    ASSERT_EQ(store_save_patched(&rig.store, 50u, nullptr, 0u), CIQR_OK);
    ASSERT_EQ(rig.load(got), CIQR_OK);
    EXPECT_EQ(got, expected_patch(expected_patch(old, 600u, patches), 50u, {}));
}

TEST(StorePatched, EveryProgramSizeGivesTheSameRecord)
{
    const Bytes old = pattern(333, 1);
    const Bytes a = pattern(37, 50); // odd length and odd offset: unaligned to every program size
    const std::vector<store_patch_t> patches = {{101u, a.data(), 37u}};
    for (uint32_t p : {1u, 2u, 4u, 8u}) { // what norflash emulates
        Rig rig(p);
        ASSERT_EQ(store_save(&rig.store, old.data(), old.size()), CIQR_OK);
        ASSERT_EQ(store_save_patched(&rig.store, 345u, patches.data(), patches.size()), CIQR_OK) << p;
        Bytes got;
        ASSERT_EQ(rig.load(got), CIQR_OK);
        EXPECT_EQ(got, expected_patch(old, 345u, patches)) << "program size " << p;
    }
}

TEST(StorePatched, BadArgumentsWriteNothing)
{
    Rig rig;
    const Bytes old = pattern(100, 5);
    ASSERT_EQ(store_save(&rig.store, old.data(), old.size()), CIQR_OK);
    norflash_stats_reset(&rig.nf);
    const Bytes a = pattern(10, 1);
    const store_patch_t outside = {95u, a.data(), 10u};
    EXPECT_EQ(store_save_patched(&rig.store, 100u, &outside, 1u), CIQR_ERR_RANGE);
    const store_patch_t wrap = {8u, a.data(), 0xFFFFFFFCu};
    EXPECT_EQ(store_save_patched(&rig.store, 100u, &wrap, 1u), CIQR_ERR_RANGE);
    EXPECT_EQ(store_save_patched(&rig.store, store_payload_max(&rig.store) + 1u, nullptr, 0u), CIQR_ERR_NO_SPACE);
    EXPECT_EQ(store_save_patched(&rig.store, 10u, nullptr, 1u), CIQR_ERR_ARG);
    EXPECT_EQ(store_save_patched(nullptr, 10u, nullptr, 0u), CIQR_ERR_ARG);
    EXPECT_EQ(rig.work_steps(), 0u);
    Bytes got;
    ASSERT_EQ(rig.load(got), CIQR_OK);
    EXPECT_EQ(got, old);
}

TEST(StorePatched, APatchThatChangesNothingWritesNothing)
{
    Rig rig;
    const Bytes old = pattern(200, 5);
    ASSERT_EQ(store_save(&rig.store, old.data(), old.size()), CIQR_OK);
    norflash_stats_reset(&rig.nf);
    const store_patch_t same = {20u, old.data() + 20, 30u};
    ASSERT_EQ(store_save_patched(&rig.store, 200u, &same, 1u), CIQR_OK);
    EXPECT_EQ(rig.work_steps(), 0u);
    const Bytes other = pattern(30, 77);
    const store_patch_t differ = {20u, other.data(), 30u};
    ASSERT_EQ(store_save_patched(&rig.store, 200u, &differ, 1u), CIQR_OK);
    EXPECT_GT(rig.work_steps(), 0u);
}

TEST(StoreRead, ReadsARangeOfTheNewestRecord)
{
    Rig rig;
    size_t len = 123;
    uint8_t buf[64];
    EXPECT_EQ(store_read(&rig.store, 0u, buf, 1u, &len), CIQR_ERR_EMPTY);
    const Bytes a = pattern(300, 1);
    const Bytes b = pattern(280, 2);
    ASSERT_EQ(store_save(&rig.store, a.data(), a.size()), CIQR_OK);
    ASSERT_EQ(store_save(&rig.store, b.data(), b.size()), CIQR_OK);
    ASSERT_EQ(store_read(&rig.store, 200u, buf, 64u, &len), CIQR_OK);
    EXPECT_EQ(len, 280u);
    EXPECT_EQ(Bytes(buf, buf + 64), Bytes(b.begin() + 200, b.begin() + 264));
    ASSERT_EQ(store_read(&rig.store, 0u, nullptr, 0u, &len), CIQR_OK); // the length alone
    EXPECT_EQ(len, 280u);
    EXPECT_EQ(store_read(&rig.store, 250u, buf, 31u, &len), CIQR_ERR_RANGE);
    EXPECT_EQ(store_read(&rig.store, 281u, buf, 0u, nullptr), CIQR_ERR_RANGE);
    EXPECT_EQ(store_read(&rig.store, 0u, nullptr, 4u, nullptr), CIQR_ERR_ARG);
}

TEST(StoreRead, NewestReadsTheRecordOfTheLastScanWithoutReadingTheOtherSlot)
{
    Rig rig(2u); // program size 2: the cached layout must follow it
    uint8_t buf[16];
    EXPECT_EQ(store_read_newest(&rig.store, 0u, buf, 1u), CIQR_ERR_EMPTY);
    const Bytes a = pattern(100, 1);
    const Bytes b = pattern(90, 2);
    ASSERT_EQ(store_save(&rig.store, a.data(), a.size()), CIQR_OK);
    ASSERT_EQ(store_save(&rig.store, b.data(), b.size()), CIQR_OK);
    norflash_stats_reset(&rig.nf);
    ASSERT_EQ(store_read_newest(&rig.store, 70u, buf, 16u), CIQR_OK);
    EXPECT_EQ(Bytes(buf, buf + 16), Bytes(b.begin() + 70, b.begin() + 86));
    EXPECT_EQ(norflash_stats(&rig.nf).reads, 1u); // one read of those bytes, no scan
    EXPECT_EQ(store_read_newest(&rig.store, 80u, buf, 11u), CIQR_ERR_RANGE);
    const store_patch_t p = {0u, a.data(), 4u};
    ASSERT_EQ(store_save_patched(&rig.store, 95u, &p, 1u), CIQR_OK); // the save updates what it reads
    ASSERT_EQ(store_read_newest(&rig.store, 0u, buf, 16u), CIQR_OK);
    EXPECT_EQ(Bytes(buf, buf + 4), Bytes(a.begin(), a.begin() + 4));
    EXPECT_EQ(Bytes(buf + 4, buf + 16), Bytes(b.begin() + 4, b.begin() + 16));
    rig.reboot();
    ASSERT_EQ(store_read_newest(&rig.store, 90u, buf, 5u), CIQR_OK);
    EXPECT_EQ(Bytes(buf, buf + 5), Bytes(5, STORE_PATCH_FILL_BYTE));
}

TEST(StoreRead, AFlippedBitInTheNewestRecordReadsTheOlderOne)
{
    Rig rig;
    const Bytes a = pattern(300, 1);
    const Bytes b = pattern(300, 2);
    ASSERT_EQ(store_save(&rig.store, a.data(), a.size()), CIQR_OK);
    ASSERT_EQ(store_save(&rig.store, b.data(), b.size()), CIQR_OK); // slot 1
    // A bit of b's payload, far from the bytes read, flips (the scan checks the whole CRC).
    rig.mem[2u * kSector + STORE_OVERHEAD_BYTES(4u) + 290u] ^= 0x01u;
    uint8_t buf[8];
    ASSERT_EQ(store_read(&rig.store, 0u, buf, 8u, nullptr), CIQR_OK);
    EXPECT_EQ(Bytes(buf, buf + 8), Bytes(a.begin(), a.begin() + 8));
}

// Cut the power at every programmed byte and erase step of a patched save:
// after the reboot the record is exactly the old one or exactly the new one.
TEST(StorePatchedPowerCut, CutAtEveryStepLeavesOldOrNewRecord)
{
    Rig setup;
    const Bytes old = pattern(700, 4);
    ASSERT_EQ(store_save(&setup.store, old.data(), old.size()), CIQR_OK);
    const Bytes a = pattern(272, 40);
    const uint8_t head[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    const std::vector<store_patch_t> patches = {{264u, head, 12u}, {276u, a.data(), 272u}, {700u, nullptr, 100u}};
    const Bytes expected = expected_patch(old, 800u, patches);
    const Bytes image = setup.mem;

    Rig probe(4u, &image);
    norflash_stats_reset(&probe.nf);
    ASSERT_EQ(store_save_patched(&probe.store, 800u, patches.data(), patches.size()), CIQR_OK);
    const uint32_t total = probe.work_steps();
    ASSERT_GT(total, 800u);
    uint32_t new_seen = 0;
    for (uint32_t n = 0; n <= total; n++) {
        Rig rig(4u, &image);
        norflash_power_cut_arm(&rig.nf, n, 1000u + n);
        const ciqr_err_t saved = store_save_patched(&rig.store, 800u, patches.data(), patches.size());
        if (n < total) {
            EXPECT_NE(saved, CIQR_OK) << "cut at " << n;
        }
        rig.reboot();
        Bytes got;
        ASSERT_EQ(rig.load(got), CIQR_OK) << "cut at step " << n;
        if (got == expected) {
            new_seen++;
        } else {
            ASSERT_EQ(got, old) << "cut at step " << n << " left a record that is neither";
            EXPECT_EQ(new_seen, 0u) << "the old record came back after the new one was committed";
        }
    }
    EXPECT_GE(new_seen, 1u);
}

} // namespace
