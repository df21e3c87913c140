// The rig::Flash contract (rig/hal.hpp) as one typed GoogleTest suite, run against every
// implementation: the Due's EefcFlash over a fake EEFC (test_due_eefc_flash.cpp) and the virtual
// Due's file-backed flash; the last test is what the store (rig/store.hpp) builds on it, a power
// cut at any page write of a stored trajectory. An implementation joins with a fixture factory
// and one line:
//
//   struct MyFlashFactory {
//     static constexpr size_t kPages = 1024;  // page_count() the port must report
//     MyFlashFactory();                       // fresh storage (memory, a temporary file, ...)
//     // A new port object over the same storage, replacing the previous one: a "power cycle".
//     // The suite calls it once before its first use of the port.
//     rig::Flash& power_cycle();
//     // Makes the controller (or the file system) fail every write_page while `on`; returns
//     // false when the target cannot be made to fail (that test is then skipped).
//     bool fail_writes(bool on);
//   };
//   INSTANTIATE_TYPED_TEST_SUITE_P(MyFlash, FlashContract, ::testing::Types<MyFlashFactory>);
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "rig/hal.hpp"
#include "rig/store.hpp"

namespace flash_contract {

constexpr size_t kPageSize = rig::Flash::kPageSize;

// Page content that differs from page to page and from seed to seed, and is neither all 0x00
// nor all 0xFF (so an erase alone, or no write, cannot pass for a write).
inline std::vector<uint8_t> pattern(size_t page, uint32_t seed) {
  std::vector<uint8_t> bytes(kPageSize);
  for (size_t i = 0; i < kPageSize; ++i) {
    bytes[i] = static_cast<uint8_t>((i * 7u + page * 13u + seed * 101u + (i >> 3) * (page >> 8)) ^
                                    (i == 0 ? page : 0) ^ (i == 1 ? page >> 8 : 0));
  }
  return bytes;
}

inline std::vector<uint8_t> snapshot(const rig::Flash& flash) {
  if (flash.data() == nullptr) return {};
  return std::vector<uint8_t>(flash.data(), flash.data() + flash.page_count() * kPageSize);
}

inline std::vector<uint8_t> page_of(const rig::Flash& flash, size_t page) {
  const uint8_t* first = flash.data() + page * kPageSize;
  return std::vector<uint8_t>(first, first + kPageSize);
}

// A power cut on top of any port: `writes_left` more page writes go through, the next one
// leaves its page with only its first half programmed (the rest erased), and every later one
// fails: the board has no power.
class PowerCut final : public rig::Flash {
 public:
  PowerCut(rig::Flash& port, int writes_left) : port_(port), writes_left_(writes_left) {}
  size_t page_count() const override { return port_.page_count(); }
  const uint8_t* data() const override { return port_.data(); }
  bool persistent() const override { return port_.persistent(); }
  bool write_page(size_t page, const uint8_t* bytes) override {
    if (writes_left_-- > 0) return port_.write_page(page, bytes);
    if (!cut_) {
      cut_ = true;
      std::vector<uint8_t> torn(kPageSize, 0xFF);
      std::memcpy(torn.data(), bytes, kPageSize / 2);
      port_.write_page(page, torn.data());
    }
    return false;
  }

 private:
  rig::Flash& port_;
  int writes_left_;
  bool cut_ = false;
};

// A digit trajectory of n points on 3 channels, distinct per seed.
inline rig::Trajectory digit_trajectory(size_t n, int seed) {
  std::vector<rig::Point3> targets;
  std::vector<uint8_t> digits;
  for (size_t k = 0; k < n; ++k) {
    targets.push_back(rig::Point3{float(k), float(seed), -185.0f});
    for (int c = 0; c < 3; ++c) digits.push_back(uint8_t((k + c * 11 + seed * 5) % 256));
  }
  rig::Trajectory t;
  t.set_digit_points(targets.data(), digits.data(), n, 3, false);
  return t;
}

}  // namespace flash_contract

template <class Factory>
class FlashContract : public ::testing::Test {
 protected:
  rig::Flash& flash() {
    if (flash_ == nullptr) flash_ = &factory_.power_cycle();
    return *flash_;
  }
  rig::Flash& power_cycle() {
    flash_ = &factory_.power_cycle();
    return *flash_;
  }
  Factory factory_;

 private:
  rig::Flash* flash_ = nullptr;
};

TYPED_TEST_SUITE_P(FlashContract);

TYPED_TEST_P(FlashContract, MapsAllItsPagesAsOneRegion) {
  rig::Flash& flash = this->flash();
  ASSERT_EQ(flash.page_count(), TypeParam::kPages);
  ASSERT_NE(flash.data(), nullptr);
  EXPECT_EQ(flash.data(), flash.data()) << "data() must stay where it is";
}

TYPED_TEST_P(FlashContract, WrittenPageReadsBackExactly) {
  rig::Flash& flash = this->flash();
  const size_t page = flash.page_count() / 2 + 3;
  const std::vector<uint8_t> bytes = flash_contract::pattern(page, 1);
  ASSERT_TRUE(flash.write_page(page, bytes.data()));
  EXPECT_EQ(flash_contract::page_of(flash, page), bytes);
}

TYPED_TEST_P(FlashContract, TakesSourceBytesAtAnyAlignment) {
  rig::Flash& flash = this->flash();
  const std::vector<uint8_t> bytes = flash_contract::pattern(5, 2);
  std::vector<uint8_t> shifted(rig::Flash::kPageSize + 3);
  std::memcpy(shifted.data() + 3, bytes.data(), rig::Flash::kPageSize);
  ASSERT_TRUE(flash.write_page(5, shifted.data() + 3));
  EXPECT_EQ(flash_contract::page_of(flash, 5), bytes);
}

TYPED_TEST_P(FlashContract, WritingAPageLeavesEveryOtherPageAlone) {
  rig::Flash& flash = this->flash();
  const size_t last = flash.page_count() - 1;
  for (size_t page : {size_t{0}, size_t{1}, size_t{2}, last - 1, last}) {
    ASSERT_TRUE(flash.write_page(page, flash_contract::pattern(page, 3).data()));
  }
  std::vector<uint8_t> expected = flash_contract::snapshot(flash);
  const std::vector<uint8_t> bytes = flash_contract::pattern(1, 4);
  ASSERT_TRUE(flash.write_page(1, bytes.data()));
  std::memcpy(expected.data() + rig::Flash::kPageSize, bytes.data(), rig::Flash::kPageSize);
  EXPECT_EQ(flash_contract::snapshot(flash), expected);
  ASSERT_TRUE(flash.write_page(last, flash_contract::pattern(last, 5).data()));
  std::memcpy(expected.data() + last * rig::Flash::kPageSize, flash_contract::pattern(last, 5).data(), rig::Flash::kPageSize);
  EXPECT_EQ(flash_contract::snapshot(flash), expected);
}

TYPED_TEST_P(FlashContract, RewritingAPageReplacesAllOfIt) {
  rig::Flash& flash = this->flash();
  const std::vector<uint8_t> zeros(rig::Flash::kPageSize, 0x00);
  const std::vector<uint8_t> ones(rig::Flash::kPageSize, 0xFF);
  const std::vector<uint8_t> bytes = flash_contract::pattern(7, 6);
  ASSERT_TRUE(flash.write_page(7, zeros.data()));
  EXPECT_EQ(flash_contract::page_of(flash, 7), zeros);
  ASSERT_TRUE(flash.write_page(7, bytes.data()));  // bits go back to 1 too: the page is erased
  EXPECT_EQ(flash_contract::page_of(flash, 7), bytes);
  ASSERT_TRUE(flash.write_page(7, ones.data()));
  EXPECT_EQ(flash_contract::page_of(flash, 7), ones);
}

TYPED_TEST_P(FlashContract, OutOfRangePageIsRefusedAndChangesNothing) {
  rig::Flash& flash = this->flash();
  ASSERT_TRUE(flash.write_page(0, flash_contract::pattern(0, 7).data()));
  const std::vector<uint8_t> before = flash_contract::snapshot(flash);
  const std::vector<uint8_t> bytes = flash_contract::pattern(0, 8);
  const size_t count = flash.page_count();
  for (size_t page : {count, count + 1, count * 64 + 1, ~size_t{0}}) {
    EXPECT_FALSE(flash.write_page(page, bytes.data())) << "page " << page;
  }
  EXPECT_EQ(flash_contract::snapshot(flash), before);
}

TYPED_TEST_P(FlashContract, ControllerErrorIsReported) {
  rig::Flash& flash = this->flash();
  if (!this->factory_.fail_writes(true)) GTEST_SKIP() << "this target cannot be made to fail";
  EXPECT_FALSE(flash.write_page(9, flash_contract::pattern(9, 9).data()));
  ASSERT_TRUE(this->factory_.fail_writes(false));
  const std::vector<uint8_t> bytes = flash_contract::pattern(9, 10);
  ASSERT_TRUE(flash.write_page(9, bytes.data())) << "a failed write must not stick";
  EXPECT_EQ(flash_contract::page_of(flash, 9), bytes);
}

TYPED_TEST_P(FlashContract, ContentSurvivesAPowerCycle) {
  rig::Flash& flash = this->flash();
  const size_t last = flash.page_count() - 1;
  ASSERT_TRUE(flash.write_page(0, flash_contract::pattern(0, 11).data()));
  ASSERT_TRUE(flash.write_page(last, flash_contract::pattern(last, 11).data()));
  const std::vector<uint8_t> before = flash_contract::snapshot(flash);
  rig::Flash& again = this->power_cycle();
  ASSERT_EQ(again.page_count(), TypeParam::kPages);
  EXPECT_EQ(flash_contract::snapshot(again), before);
  EXPECT_EQ(flash_contract::page_of(again, last), flash_contract::pattern(last, 11));
}

TYPED_TEST_P(FlashContract, EveryPageIndexCanBeWritten) {
  rig::Flash& flash = this->flash();
  const size_t count = flash.page_count();
  for (size_t page = 0; page < count; ++page) {
    ASSERT_TRUE(flash.write_page(page, flash_contract::pattern(page, 12).data())) << "page " << page;
  }
  for (size_t page = 0; page < count; ++page) {
    ASSERT_EQ(flash_contract::page_of(flash, page), flash_contract::pattern(page, 12)) << "page " << page;
  }
  rig::Flash& again = this->power_cycle();
  for (size_t page = 0; page < count; ++page) {
    ASSERT_EQ(flash_contract::page_of(again, page), flash_contract::pattern(page, 12)) << "page " << page;
  }
}

TYPED_TEST_P(FlashContract, APowerCutAtAnyPageWriteOfAStoredTrajectoryLeavesTheOldOneOrTheNew) {
  using flash_contract::digit_trajectory;
  const rig::Trajectory next = digit_trajectory(rig::kMaxStoredPoints, 2);
  rig::PlaySettings settings;
  settings.dwell_ms = 100;
  const int writes = 1 + int(rig::kMaxStoredPoints * 15 / rig::Flash::kPageSize);  // 15 data pages
  for (int k = 0; k <= writes; ++k) {
    const rig::Trajectory previous = digit_trajectory(10 + k, 1);  // a new "previous" each time
    {
      rig::Store store(this->flash());
      ASSERT_TRUE(store.save_trajectory(previous, settings, rig::StoreOptions{}));
      flash_contract::PowerCut cut(this->flash(), k);
      rig::Store cut_store(cut);
      ASSERT_EQ(cut_store.save_trajectory(next, settings, rig::StoreOptions{}), k >= writes) << k;
    }
    rig::Store after(this->power_cycle());
    rig::RecordSummary summary;
    const uint8_t* record = after.trajectory(&summary);
    ASSERT_NE(record, nullptr) << "cut at write " << k << ": nothing stored";
    rig::Trajectory loaded;
    ASSERT_TRUE(rig::load_record(record, &loaded, &settings));
    const rig::Trajectory& expected = k >= writes ? next : previous;
    ASSERT_EQ(loaded.point_count(), expected.point_count()) << "cut at write " << k;
    for (uint32_t i = 0; i < expected.point_count(); ++i) {
      ASSERT_EQ(std::memcmp(loaded.digits(i), expected.digits(i), 3), 0) << k << " point " << i;
      ASSERT_EQ(loaded.point(i).y, expected.point(i).y) << k << " point " << i;
    }
  }
}

REGISTER_TYPED_TEST_SUITE_P(FlashContract, MapsAllItsPagesAsOneRegion, WrittenPageReadsBackExactly,
                            TakesSourceBytesAtAnyAlignment, WritingAPageLeavesEveryOtherPageAlone,
                            RewritingAPageReplacesAllOfIt, OutOfRangePageIsRefusedAndChangesNothing,
                            ControllerErrorIsReported, ContentSurvivesAPowerCycle,
                            EveryPageIndexCanBeWritten,
                            APowerCutAtAnyPageWriteOfAStoredTrajectoryLeavesTheOldOneOrTheNew);
