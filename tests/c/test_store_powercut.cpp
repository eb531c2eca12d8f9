// THE POWER-CUT TEST: cut the power at every programmed byte and every erase
// step of a save, reboot, and check the store returns exactly the old record
// or exactly the new one, never anything else, never an error.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "store_rig.hpp"

namespace {

using store_rig::Bytes;
using store_rig::Geometry;
using store_rig::Rig;

Bytes payload(size_t n, uint32_t salt)
{
    Bytes p(n);
    uint32_t x = salt * 2654435761u + 1u;
    for (auto &b : p) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        b = static_cast<uint8_t>(x);
    }
    return p;
}

const Geometry kGeometries[] = {
    {256u, 32u, 1u, false}, {256u, 32u, 2u, false}, {256u, 32u, 4u, false},
    {256u, 32u, 8u, false}, {256u, 32u, 8u, true},  {256u, 0u, 4u, false},  // erase in one step
};

// Work steps (programmed bytes + erase steps) a save of @p next takes on @p image.
uint32_t steps_of_save(const Geometry &g, const Bytes &image, const Bytes &next)
{
    Rig rig(g, &image);
    norflash_stats_reset(&rig.nf);
    EXPECT_EQ(rig.save(next), CIQR_OK);
    return rig.work_steps();
}

// Cut a save of @p b over @p image at every work step; after each reboot the
// store must hold exactly @p a (or, if @p a is empty, nothing) or exactly @p b.
void cut_everywhere(const Geometry &g, const Bytes &image, const Bytes *a, const Bytes &b, uint32_t seed)
{
    const uint32_t total = steps_of_save(g, image, b);
    const uint32_t commit_bytes = STORE_ROUND_UP(STORE_COMMIT_BYTES, g.program_size);
    ASSERT_GT(total, commit_bytes);
    uint32_t first_b = total + 1u;
    for (uint32_t n = 0; n <= total; n++) {
        Rig rig(g, &image);
        norflash_power_cut_arm(&rig.nf, n, seed + n);
        const ciqr_err_t saved = rig.save(b);
        if (n < total) {
            ASSERT_EQ(saved, CIQR_ERR_FLASH) << g.name() << " cut after " << n << " of " << total;
        } else {
            ASSERT_EQ(saved, CIQR_OK) << g.name();
        }
        rig.reboot();
        Bytes got;
        const ciqr_err_t loaded = rig.load(got);
        const bool is_b = loaded == CIQR_OK && got == b;
        if (a != nullptr) {
            ASSERT_EQ(loaded, CIQR_OK) << g.name() << " cut after " << n << " of " << total;
            ASSERT_TRUE(got == *a || is_b) << g.name() << " cut after " << n << ": neither old nor new";
        } else {
            ASSERT_TRUE(loaded == CIQR_ERR_EMPTY || is_b) << g.name() << " cut after " << n << ": err " << loaded;
        }
        // Before the commit word is being programmed B cannot exist; once the
        // save has finished it must.
        if (n < total - commit_bytes) {
            ASSERT_FALSE(is_b) << g.name() << " B valid before its commit word, cut after " << n;
        }
        if (is_b && first_b > total) {
            first_b = n;
        }
        if (n >= first_b) {
            ASSERT_TRUE(is_b) << g.name() << " B came and went at " << n;
        }
        // The store carries on after the cut: the next save works and the
        // record that survived the cut is still kept as the older one.
        const Bytes c = payload(b.size() + 1u, seed ^ 0xC0u);
        ASSERT_EQ(rig.save(c), CIQR_OK) << g.name() << " after cut " << n;
        rig.reboot();
        Bytes after;
        ASSERT_EQ(rig.load(after), CIQR_OK);
        ASSERT_EQ(after, c);
        store_status_t st{};
        ASSERT_EQ(store_status(&rig.store, &st), CIQR_OK);
        if (a != nullptr || is_b) {
            ASSERT_EQ(st.state[1 - st.newest], STORE_SLOT_VALID) << g.name() << " survivor lost at " << n;
        }
    }
    EXPECT_LE(first_b, total);
}

TEST(StorePowerCut, CutAtEveryStepOfASaveLeavesOldOrNewRecord)
{
    for (const Geometry &g : kGeometries) {
        for (uint32_t seed : {1u, 77u}) {
            // A committed in slot 0, slot 1 blank: B goes to slot 1.
            Rig rig(g);
            const Bytes a = payload(45, 1), b = payload(45, 2);
            ASSERT_EQ(rig.save(a), CIQR_OK);
            cut_everywhere(g, rig.mem, &a, b, seed);
        }
    }
}

TEST(StorePowerCut, CutWhileOverwritingTheOlderRecordLeavesTheNewest)
{
    for (const Geometry &g : kGeometries) {
        // A0 (older) in slot 0, A in slot 1: B's erase destroys A0, never A.
        Rig rig(g);
        const Bytes a0 = payload(60, 10), a = payload(37, 11), b = payload(52, 12);
        ASSERT_EQ(rig.save(a0), CIQR_OK);
        ASSERT_EQ(rig.save(a), CIQR_OK);
        cut_everywhere(g, rig.mem, &a, b, 5u);
    }
}

TEST(StorePowerCut, CutDuringTheVeryFirstSaveLeavesNothingOrNewRecord)
{
    for (const Geometry &g : kGeometries) {
        const Bytes blank(3u * g.sector_bytes, 0xFF);
        cut_everywhere(g, blank, nullptr, payload(40, 3), 9u);
    }
}

TEST(StorePowerCut, CutOverGarbageLeftByAnEarlierCut)
{
    // Slot 1 holds the remains of an interrupted save (header, half a payload,
    // no commit); the next save goes there again and is cut again.
    const Geometry g{256u, 32u, 4u, false};
    Rig rig(g);
    const Bytes a = payload(45, 1);
    ASSERT_EQ(rig.save(a), CIQR_OK);
    norflash_power_cut_arm(&rig.nf, 8u + 24u + 4u + 20u, 3u);
    ASSERT_EQ(rig.save(payload(45, 2)), CIQR_ERR_FLASH);
    rig.reboot();
    store_status_t st{};
    ASSERT_EQ(store_status(&rig.store, &st), CIQR_OK);
    ASSERT_EQ(st.state[1], STORE_SLOT_UNCOMMITTED);
    cut_everywhere(g, rig.mem, &a, payload(70, 4), 21u);
}

// Many saves in a row, each cut at a pseudo-random step (or not at all), with
// sizes that shrink and grow: after every reboot the store holds the last
// committed record or the one being saved.
TEST(StorePowerCut, RepeatedSavesWithCutsAlwaysKeepTheLastCommitted)
{
    for (const Geometry &g : {Geometry{256u, 32u, 4u, false}, Geometry{256u, 64u, 8u, true}}) {
        Rig rig(g);
        Bytes committed;  // empty: nothing committed yet
        bool have = false;
        uint32_t rng = 2024u;
        uint32_t cuts = 0, commits = 0;
        const uint32_t max_len = static_cast<uint32_t>(store_payload_max(&rig.store));
        for (uint32_t i = 0; i < 400; i++) {
            rng = rng * 1664525u + 1013904223u;
            const Bytes next = payload(1u + (rng >> 8) % max_len, i);
            rng = rng * 1664525u + 1013904223u;
            const bool cut = (rng >> 28) != 0u;  // 15 in 16 saves are cut
            rng = rng * 1664525u + 1013904223u;
            if (cut) {
                norflash_power_cut_arm(&rig.nf, (rng >> 8) % (next.size() + 64u), rng);
            }
            const ciqr_err_t saved = rig.save(next);
            norflash_power_cut_disarm(&rig.nf);
            cuts += saved != CIQR_OK ? 1u : 0u;
            rig.reboot();
            Bytes got;
            const ciqr_err_t loaded = rig.load(got);
            if (saved == CIQR_OK) {
                ASSERT_EQ(loaded, CIQR_OK) << i;
                ASSERT_EQ(got, next) << i;
            } else if (have) {
                ASSERT_EQ(loaded, CIQR_OK) << g.name() << " save " << i;
                ASSERT_TRUE(got == committed || got == next) << g.name() << " save " << i;
            } else {
                ASSERT_TRUE(loaded == CIQR_ERR_EMPTY || (loaded == CIQR_OK && got == next)) << i;
            }
            if (loaded == CIQR_OK) {
                commits += got == next ? 1u : 0u;
                committed = got;
                have = true;
            }
        }
        // The mix really had both outcomes many times.
        EXPECT_GT(cuts, 200u);
        EXPECT_GT(commits, 30u);
    }
}

TEST(StorePowerCut, CutDuringEraseAllNeverBringsBackTheOlderRecord)
{
    const Geometry g{256u, 16u, 4u, false};
    for (int newest_slot = 0; newest_slot < 2; newest_slot++) {
        Rig rig(g);
        const Bytes old_rec = payload(30, 1), newest = payload(30, 2);
        if (newest_slot == 1) {
            ASSERT_EQ(rig.save(old_rec), CIQR_OK);
            ASSERT_EQ(rig.save(newest), CIQR_OK);
        } else {
            ASSERT_EQ(rig.save(payload(30, 0)), CIQR_OK);
            ASSERT_EQ(rig.save(old_rec), CIQR_OK);
            ASSERT_EQ(rig.save(newest), CIQR_OK);
        }
        const Bytes image = rig.mem;
        const uint32_t total = 2u * (g.sector_bytes / g.erase_step_bytes);
        for (uint32_t n = 0; n <= total; n++) {
            Rig cut(g, &image);
            norflash_power_cut_arm(&cut.nf, n, n + 1u);
            const ciqr_err_t erased = store_erase_all(&cut.store);
            ASSERT_EQ(erased, n < total ? CIQR_ERR_FLASH : CIQR_OK) << n;
            cut.reboot();
            Bytes got;
            const ciqr_err_t loaded = cut.load(got);
            ASSERT_TRUE(loaded == CIQR_ERR_EMPTY || (loaded == CIQR_OK && got == newest))
                << "slot " << newest_slot << " cut after " << n << " brought back an older record";
            if (n == total) {
                ASSERT_EQ(loaded, CIQR_ERR_EMPTY);
            }
        }
    }
}

// The reference board's geometry: 16 KB sectors (erase in 1 KB steps),
// 4-byte programs, the blob of a 30-parameter table (282 bytes).
TEST(StorePowerCut, Stm32f4SectorsWithAParameterSizedRecord)
{
    const Geometry g{16384u, 1024u, 4u, false};
    Rig rig(g);
    const Bytes a = payload(12 + 9 * 30, 1), b = payload(12 + 9 * 30, 2);
    ASSERT_EQ(rig.save(a), CIQR_OK);
    cut_everywhere(g, rig.mem, &a, b, 31u);
}

}  // namespace
