#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "phasecast/error.h"
#include "phasecast/ring.h"

namespace phasecast {
namespace {

TEST(RingIndex, FillsInOrderThenOverwritesTheOldest) {
  RingIndex ring(3);
  EXPECT_EQ(ring.size(), 0);
  EXPECT_EQ(ring.push(), 0);
  EXPECT_EQ(ring.push(), 1);
  EXPECT_FALSE(ring.full());
  EXPECT_EQ(ring.back(1), 1);
  EXPECT_EQ(ring.back(2), 0);
  EXPECT_EQ(ring.push(), 2);
  EXPECT_TRUE(ring.full());
  EXPECT_EQ(ring.next(), 0);  // the oldest's slot
  EXPECT_EQ(ring.push(), 0);
  EXPECT_EQ(ring.size(), 3);
  EXPECT_EQ(ring.back(1), 0);
  EXPECT_EQ(ring.back(3), 1);
  ring.clear();
  EXPECT_EQ(ring.size(), 0);
  EXPECT_EQ(ring.push(), 0);
}

TEST(RingIndex, ACapacityBelowOneIsRefusedWithTheValue) {
  try {
    RingIndex ring(0);
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("got 0"), std::string::npos) << e.what();
  }
}

TEST(Ring, BackCountsFromTheLatestAcrossTheWrap) {
  Ring<int> ring(4);
  for (int v = 1; v <= 10; ++v) {
    ring.push(v);
    for (int back = 1; back <= ring.size(); ++back) EXPECT_EQ(ring.back(back), v - back + 1) << v << " " << back;
  }
  EXPECT_EQ(ring.oldest_when_full(), 7);
  std::vector<int> held(ring.held().begin(), ring.held().end());
  std::sort(held.begin(), held.end());
  EXPECT_EQ(held, (std::vector<int>{7, 8, 9, 10}));
}

TEST(Ring, HeldIsOnlyWhatWasPushedSinceTheClear) {
  Ring<double> ring(5);
  for (double v : {1.0, 2.0, 3.0, 4.0, 5.0, 6.0}) ring.push(v);
  ring.clear();
  ring.push(9.0);
  ring.push(8.0);
  ASSERT_EQ(ring.held().size(), 2u);
  EXPECT_EQ(ring.held()[0], 9.0);
  EXPECT_EQ(ring.held()[1], 8.0);
}

}  // namespace
}  // namespace phasecast
