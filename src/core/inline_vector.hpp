#pragma once
/// @file
/// A vector that keeps up to N elements inside itself and moves to the heap only beyond: for the
/// per-step bookkeeping of the solver (a few levels, a few rows), which otherwise cost a heap
/// allocation and a free per container and step (docs/solver.md, "Measured"). Internal to the
/// library; T must be trivially copyable (the elements are copied as values, never destroyed).

#include <algorithm>
#include <array>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace jointlimits::core {

template <class T, std::size_t N>
class InlineVector {
  static_assert(std::is_trivially_copyable_v<T>, "InlineVector holds trivially copyable values only");

 public:
  InlineVector() = default;
  InlineVector(std::size_t n, const T& value) { assign(n, value); }
  InlineVector(const InlineVector&) = default;
  InlineVector& operator=(const InlineVector&) = default;
  /// A moved-from vector is empty (and usable), as a moved-from std::vector.
  InlineVector(InlineVector&& other) noexcept : local_(other.local_), heap_(std::move(other.heap_)), size_(other.size_) {
    other.heap_.clear();
    other.size_ = 0;
  }
  InlineVector& operator=(InlineVector&& other) noexcept {
    if (this != &other) {
      local_ = other.local_;
      heap_ = std::move(other.heap_);
      size_ = other.size_;
      other.heap_.clear();
      other.size_ = 0;
    }
    return *this;
  }

  [[nodiscard]] std::size_t size() const { return size_; }
  [[nodiscard]] bool empty() const { return size_ == 0; }
  [[nodiscard]] T* data() { return heap_.empty() ? local_.data() : heap_.data(); }
  [[nodiscard]] const T* data() const { return heap_.empty() ? local_.data() : heap_.data(); }
  T& operator[](std::size_t i) { return data()[i]; }
  const T& operator[](std::size_t i) const { return data()[i]; }
  T* begin() { return data(); }
  T* end() { return data() + size_; }
  const T* begin() const { return data(); }
  const T* end() const { return data() + size_; }
  T& back() { return data()[size_ - 1]; }
  const T& back() const { return data()[size_ - 1]; }

  void clear() { size_ = 0; }

  /// n copies of value.
  void assign(std::size_t n, const T& value) {
    const T copy = value;  // value may refer to an element that grow() moves
    grow(n);
    std::fill(data(), data() + n, copy);
    size_ = n;
  }

  /// Keeps the first min(n, size()) elements; new ones are value-initialised.
  void resize(std::size_t n) {
    grow(n);
    std::fill(data() + std::min(n, size_), data() + n, T{});
    size_ = n;
  }

  void push_back(const T& value) {
    const T copy = value;  // value may refer to an element that grow() moves
    grow(size_ + 1);
    data()[size_++] = copy;
  }

 private:
  // Room for n elements, the current ones kept.
  void grow(std::size_t n) {
    if (n <= capacity()) return;
    std::vector<T> bigger(data(), data() + size_);
    bigger.resize(std::max(n, 2 * capacity()));
    heap_ = std::move(bigger);
  }
  [[nodiscard]] std::size_t capacity() const { return heap_.empty() ? N : heap_.size(); }

  std::array<T, N> local_{};
  std::vector<T> heap_;  // in use when not empty
  std::size_t size_ = 0;
};

}  // namespace jointlimits::core
