// A list of protocol frames with its capacity in the type: the frames of one cycle, of one
// batch, or held for the next cycle. No heap; a frame beyond the capacity is not stored but
// counted, never written over an earlier one.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/protocol/frame.hpp"

namespace dservo::buslink {

template <std::size_t N>
class FrameList {
 public:
  static constexpr std::size_t kCapacity = N;

  // False (and counted) when full.
  bool push(const protocol::Frame& f) {
    if (size_ == N) {
      if (dropped_ != UINT64_MAX) ++dropped_;
      return false;
    }
    frames_[size_++] = f;
    return true;
  }
  void clear() { size_ = 0; }
  bool full() const { return size_ == N; }
  bool empty() const { return size_ == 0; }
  std::size_t size() const { return size_; }
  const protocol::Frame& operator[](std::size_t i) const { return frames_[i]; }
  const protocol::Frame* data() const { return frames_.data(); }
  const protocol::Frame* begin() const { return frames_.data(); }
  const protocol::Frame* end() const { return frames_.data() + size_; }
  uint64_t dropped() const { return dropped_; }  // frames refused because the list was full

 private:
  std::array<protocol::Frame, N> frames_{};
  std::size_t size_ = 0;
  uint64_t dropped_ = 0;
};

}  // namespace dservo::buslink
