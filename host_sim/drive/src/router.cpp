#include "dservo/sim/router.hpp"

namespace dservo::sim {

namespace dp = dservo::protocol;

Router::Router(const std::vector<int>& joints) {
  drive_of_joint_.fill(kNoDrive);
  for (std::size_t k = 0; k < joints.size(); ++k) {
    drive_of_joint_[static_cast<std::size_t>(joints[k])] = static_cast<int>(k);
  }
  gates_.assign(joints.size(), {});
}

bool Router::is_own(std::uint32_t id) const {
  if (id == dp::kSyncCobId) return true;
  dp::CobIdParts p;
  if (!dp::split_cob_id(id, p)) return false;
  if (p.node_id > dp::kMaxJoints || drive_of_joint_[p.node_id] == kNoDrive) return false;
  return p.function == dp::FunctionCode::kEmcy || p.function == dp::FunctionCode::kTpdo1 ||
         p.function == dp::FunctionCode::kTpdo2 || p.function == dp::FunctionCode::kSdoTx ||
         p.function == dp::FunctionCode::kHeartbeat;
}

Route Router::route(const dp::Frame& f) const {
  const auto to_joint = [this](std::size_t joint) {
    const int k = drive_of_joint_[joint];
    return k == kNoDrive ? Route{} : Route{Route::Kind::kDrive, static_cast<std::size_t>(k)};
  };
  if (f.id == dp::kNmtCobId) {
    if (f.len == 2 && f.data[1] == 0) return Route{Route::Kind::kAllDrives, 0};
    if (f.len == 2 && f.data[1] >= 1 && f.data[1] <= dp::kMaxJoints) return to_joint(f.data[1]);
    return {};
  }
  dp::CobIdParts p;
  if (!dp::split_cob_id(f.id, p)) return {};
  if ((p.function == dp::FunctionCode::kRpdo1 || p.function == dp::FunctionCode::kSdoRx) &&
      p.node_id <= dp::kMaxJoints) {
    return to_joint(p.node_id);
  }
  if (p.function == dp::FunctionCode::kHeartbeat && p.node_id > dp::kControllerNodeIdBase &&
      p.node_id <= dp::kControllerNodeIdBase + dp::kMaxJoints) {
    return to_joint(static_cast<std::size_t>(p.node_id - dp::kControllerNodeIdBase));
  }
  return {};
}

bool Router::all_ended() const {
  for (const auto& g : gates_) {
    if (!g.ended()) return false;
  }
  return true;
}

std::uint64_t Router::dropped() const {
  std::uint64_t n = 0;
  for (const auto& g : gates_) n += g.dropped();
  return n;
}

}  // namespace dservo::sim
