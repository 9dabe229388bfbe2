/// @file
/// A fixed-capacity ring of the latest entries: the one index arithmetic behind every
/// history the estimator keeps (frames, residuals, predictions, levels, intervals, times).
#pragma once

#include <span>
#include <string>
#include <vector>

#include "phasecast/error.h"

namespace phasecast {

/// Which slot of a ring of `capacity` slots holds which entry. Slots fill in order from
/// 0, then the oldest is overwritten. It holds no values: a ring of scalars is Ring<T>; a
/// ring of D-vectors keeps them as the columns of a D x capacity matrix and asks this
/// index for the column.
class RingIndex {
 public:
  /// Precondition: capacity >= 1.
  explicit RingIndex(int capacity = 1) : capacity_(capacity) {
    if (capacity < 1) throw Error("RingIndex: capacity must be >= 1, got " + std::to_string(capacity));
  }

  int capacity() const { return capacity_; }
  int size() const { return size_; }  ///< entries held, at most capacity()
  bool full() const { return size_ == capacity_; }
  void clear() { size_ = next_ = 0; }

  /// The slot the next push() claims: the oldest entry's once full.
  int next() const { return next_; }
  /// Claim the next slot for a new entry and return it.
  int push() {
    const int slot = next_;
    next_ = next_ + 1 == capacity_ ? 0 : next_ + 1;
    if (size_ < capacity_) ++size_;
    return slot;
  }
  /// The slot of the entry pushed `back` pushes ago, 1 <= back <= capacity (1: the
  /// latest). Past size() it names a slot not written since the last clear(), which holds
  /// whatever its owner put there.
  int back(int back) const { return (next_ - back + capacity_) % capacity_; }

 private:
  int capacity_;
  int size_ = 0, next_ = 0;
};

/// The latest `capacity` values of type T.
template <typename T>
class Ring {
 public:
  explicit Ring(int capacity = 1) : index_(capacity), values_(static_cast<std::size_t>(capacity)) {}

  int capacity() const { return index_.capacity(); }
  int size() const { return index_.size(); }
  bool full() const { return index_.full(); }
  void clear() { index_.clear(); }

  void push(const T& value) { values_[static_cast<std::size_t>(index_.push())] = value; }
  /// The value pushed `back` pushes ago (1: the latest), 1 <= back <= size().
  const T& back(int back) const { return values_[static_cast<std::size_t>(index_.back(back))]; }
  /// The value the next push overwrites (the oldest, once full).
  const T& oldest_when_full() const { return values_[static_cast<std::size_t>(index_.next())]; }
  /// The values held, in slot order (not time order): for statistics that ignore order.
  std::span<const T> held() const { return {values_.data(), static_cast<std::size_t>(size())}; }

 private:
  RingIndex index_;
  std::vector<T> values_;
};

}  // namespace phasecast
