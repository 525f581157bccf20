// One joint and one drive (scripted_drive.hpp) in the test process, stepped cycle by cycle:
// the joint's frames go to the drive at once, the drive's frames of the next cycle come back.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <vector>

#include "dservo/joint/joint.hpp"
#include "scripted_drive.hpp"

namespace dservo::joint {

namespace dp = dservo::protocol;
using dservo::testing::ScriptedDrive;

// One joint and one drive, stepped cycle by cycle; the joint's frames go to the drive at once.
template <class S = control::FloatScalars<double>>
struct Rig {
  Joint<S> joint;
  ScriptedDrive drive;
  StepOutputs out;
  uint32_t cycle = 0;
  std::vector<dp::Frame> sent;  // everything the joint emitted, in order
  std::vector<uint32_t> sent_cycle;
  // Per-cycle hook on the drive's frames before the joint sees them.
  std::function<void(std::vector<dp::Frame>&)> tamper;

  explicit Rig(const JointConfig& c) {
    EXPECT_TRUE(joint.init(c).ok());
    joint.start(out);
    forward();
    drive.receive(drive.boot());  // (a drive ignores its own boot-up; keeps the API symmetric)
  }
  void forward() {
    for (std::size_t i = 0; i < out.count; ++i) {
      sent.push_back(out.frames[i]);
      sent_cycle.push_back(cycle);
      drive.receive(out.frames[i]);
    }
  }
  void step(std::vector<dp::Frame> frames, StepInputs extra = {}) {
    if (tamper) tamper(frames);
    extra.cycle = cycle;
    extra.sync_counter = drive.sync_counter;  // the cycle drive.produce() made
    extra.frames = frames.data();
    extra.frame_count = frames.size();
    joint.step(extra, out);
    forward();
    ++cycle;
  }
  void run(int n, StepInputs extra = {}) {
    for (int i = 0; i < n; ++i) step(drive.produce(), extra);
  }
  bool run_until(Phase p, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      if (joint.phase() == p) return true;
      step(drive.produce());
    }
    return joint.phase() == p;
  }
  std::vector<dp::Frame> sent_since(std::size_t from, uint32_t id) const {
    std::vector<dp::Frame> v;
    for (std::size_t i = from; i < sent.size(); ++i) {
      if (sent[i].id == id) v.push_back(sent[i]);
    }
    return v;
  }
  std::vector<dp::emcy::Emergency> emcys_since(std::size_t from) const {
    std::vector<dp::emcy::Emergency> v;
    for (std::size_t i = from; i < sent.size(); ++i) {
      uint8_t n;
      dp::emcy::Emergency e;
      if (dp::emcy::decode_emcy(sent[i], n, e)) v.push_back(e);
    }
    return v;
  }
};

inline dp::Frame nmt_frame(uint8_t cs, uint8_t node) {  // what `cansend vcan0 000#<cs><node>` puts out
  dp::Frame f;
  f.id = 0;
  f.len = 2;
  f.data[0] = cs;
  f.data[1] = node;
  return f;
}

}  // namespace dservo::joint
