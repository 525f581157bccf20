// Counting the program's heap allocations: linking dservo_alloc_count replaces the global
// operator new with one that counts every call (any thread) and then allocates with malloc.
// dservo-fw reports the allocations of its running loop in its summary (and the tests assert
// 0); the tests of the loop paths count the allocations of the code under test.
#pragma once

namespace dservo::alloc_count {

// Calls of the global operator new (and new[]) since the program started.
long total();

// The allocations between start() and stop() (or up to now, while started).
class Window {
 public:
  void start() {
    begin_ = total();
    running_ = true;
  }
  void stop() {
    end_ = total();
    running_ = false;
  }
  long count() const { return (running_ ? total() : end_) - begin_; }

 private:
  long begin_ = 0;
  long end_ = 0;
  bool running_ = false;
};

}  // namespace dservo::alloc_count
