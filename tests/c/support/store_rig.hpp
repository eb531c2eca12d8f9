// A two-slot store over the NOR flash emulation, for the store's tests: a
// flash image of three sectors, [unused][slot 0][slot 1], of one geometry.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

extern "C" {
#include "norflash.h"
#include "store.h"
}

namespace store_rig {

constexpr uint32_t kBase = 0x08000000u;

using Bytes = std::vector<uint8_t>;

struct Geometry {
    uint32_t sector_bytes;
    uint32_t erase_step_bytes;
    uint32_t program_size;
    bool ecc; // program only erased bytes (the F7's ECC flash)
    std::string name() const
    {
        return std::to_string(sector_bytes) + "B sectors, P=" + std::to_string(program_size) +
               (ecc ? " ECC" : "");
    }
};

struct Rig {
    Geometry g;
    norflash_region_t region;
    Bytes mem;
    norflash_t nf{};
    store_flash_t flash{};
    store_settings_t settings{};
    store_t store{};

    /* A blank flash, or a copy of @p image (a flash that was written before). */
    explicit Rig(const Geometry &geometry, const Bytes *image = nullptr)
        : g(geometry), region{3u, geometry.sector_bytes},
          mem(image != nullptr ? *image : Bytes(3u * geometry.sector_bytes, 0xFF))
    {
        norflash_settings_t s{};
        s.base_addr = kBase;
        s.regions = &region;
        s.region_count = 1u;
        s.program_size_bytes = g.program_size;
        s.erase_step_bytes = g.erase_step_bytes;
        s.program_requires_erased = g.ecc;
        EXPECT_EQ(norflash_init(&nf, &s, mem.data(), mem.size(), nullptr, 0), CIQR_OK);
        flash = norflash_flash(&nf);
        settings.slot_addr[0] = kBase + g.sector_bytes;
        settings.slot_addr[1] = kBase + 2u * g.sector_bytes;
        settings.slot_size_bytes = g.sector_bytes;
        settings.kind = STORE_KIND_DEFAULT;
        EXPECT_EQ(store_init(&store, &settings, &flash), CIQR_OK);
    }
    ciqr_err_t save(const Bytes &b) { return store_save(&store, b.data(), b.size()); }
    // Power back on and a fresh store state over the same bytes: a reboot.
    void reboot()
    {
        norflash_power_restore(&nf);
        store = store_t{};
        ASSERT_EQ(store_init(&store, &settings, &flash), CIQR_OK);
    }
    // The loaded payload (empty on an error), and the error.
    ciqr_err_t load(Bytes &out)
    {
        out.assign(g.sector_bytes, 0);
        size_t len = 0;
        const ciqr_err_t err = store_load(&store, out.data(), out.size(), &len);
        out.resize(err == CIQR_OK ? len : 0u);
        return err;
    }
    // Flash work so far: programmed bytes and erase steps, where a cut can land.
    uint32_t work_steps() const
    {
        const norflash_stats_t st = norflash_stats(&nf);
        return st.bytes_programmed + st.erase_steps;
    }
};

} // namespace store_rig
