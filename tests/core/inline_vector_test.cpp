// Tests of src/core/inline_vector.hpp, the solver's allocation-free bookkeeping container.

#include "../../src/core/inline_vector.hpp"

#include <vector>

#include <gtest/gtest.h>

namespace {

using jointlimits::core::InlineVector;

// The same operations on an InlineVector and a std::vector give the same contents, inside the
// inline capacity and past it (where the elements move to the heap).
TEST(InlineVector, MatchesStdVectorAcrossTheInlineCapacity) {
  InlineVector<int, 4> a;
  std::vector<int> b;
  for (int i = 0; i < 11; ++i) {
    a.push_back(i * i);
    b.push_back(i * i);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::vector<int>(a.begin(), a.end()), b);
    EXPECT_EQ(a.back(), b.back());
  }
  a.resize(13);
  b.resize(13);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), b);  // new elements value-initialised
  a.resize(2);
  b.resize(2);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), b);
  a.assign(7, -1);
  b.assign(7, -1);
  EXPECT_EQ(std::vector<int>(a.begin(), a.end()), b);
  a.clear();
  EXPECT_TRUE(a.empty());
}

// push_back of one of its own elements, at the moment the storage grows.
TEST(InlineVector, PushBackOfOwnElementSurvivesGrowth) {
  InlineVector<double, 2> a;
  a.push_back(1.5);
  a.push_back(2.5);
  a.push_back(a[0]);  // grows past the inline capacity while reading a[0]
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a[2], 1.5);
}

// Copies are independent, inline or on the heap.
TEST(InlineVector, CopiesAreIndependent) {
  for (int n : {3, 9}) {
    InlineVector<int, 4> a;
    for (int i = 0; i < n; ++i) a.push_back(i);
    InlineVector<int, 4> b = a;
    b[0] = 100;
    EXPECT_EQ(a[0], 0);
    EXPECT_EQ(b.size(), a.size());
    EXPECT_EQ(b[static_cast<std::size_t>(n - 1)], n - 1);
  }
}

// A moved-from vector is empty and usable again, whether its elements were inline or on the heap.
TEST(InlineVector, MovedFromIsEmptyAndUsable) {
  for (int n : {3, 9}) {
    InlineVector<int, 4> a;
    for (int i = 0; i < n; ++i) a.push_back(i);
    InlineVector<int, 4> b = std::move(a);
    EXPECT_EQ(b.size(), static_cast<std::size_t>(n));
    EXPECT_EQ(b[static_cast<std::size_t>(n - 1)], n - 1);
    EXPECT_TRUE(a.empty());  // NOLINT(bugprone-use-after-move): the state under test
    for (int i = 0; i < 6; ++i) a.push_back(10 + i);
    EXPECT_EQ(a.size(), 6u);
    EXPECT_EQ(a[5], 15);
    InlineVector<int, 4> c;
    c = std::move(b);
    EXPECT_EQ(c.size(), static_cast<std::size_t>(n));
    EXPECT_TRUE(b.empty());  // NOLINT(bugprone-use-after-move)
  }
}

// assign() of one of its own elements, at the moment the storage grows.
TEST(InlineVector, AssignOfOwnElementSurvivesGrowth) {
  InlineVector<int, 2> a;
  for (int i = 0; i < 3; ++i) a.push_back(7 + i);  // on the heap
  a.assign(40, a[1]);
  ASSERT_EQ(a.size(), 40u);
  for (int v : a) EXPECT_EQ(v, 8);
}

}  // namespace
