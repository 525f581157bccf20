#include "dservo/buslink/filters.hpp"

#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/system.hpp"

namespace dservo::buslink {

CobIdList controller_listens_to(uint8_t drive_node_id) {
  namespace p = dservo::protocol;
  CobIdList l;
  l.add(p::kNmtCobId);
  l.add(p::kSyncCobId);
  for (p::FunctionCode fc :
       {p::FunctionCode::kEmcy, p::FunctionCode::kTpdo1, p::FunctionCode::kTpdo2,
        p::FunctionCode::kSdoTx, p::FunctionCode::kHeartbeat}) {
    l.add(p::cob_id(fc, drive_node_id));
  }
  return l;
}

CobIdList commanded_controller_listens_to(uint8_t drive_node_id, uint8_t controller_node_id) {
  CobIdList l = controller_listens_to(drive_node_id);
  const CobIdList sys_ids = system_bus_controller_listens_to(controller_node_id);
  for (std::size_t i = 0; i < sys_ids.count; ++i) l.add(sys_ids.ids[i]);
  return l;
}

CobIdList system_bus_controller_listens_to(uint8_t controller_node_id) {
  namespace p = dservo::protocol;
  namespace sys = dservo::protocol::system;
  CobIdList l;
  for (uint32_t base : {sys::kCobCommand, sys::kCobSetpoint, sys::kCobKnotPosition, sys::kCobKnotVelocity}) {
    l.add(sys::system_cob_id(base, controller_node_id));
  }
  l.add(p::cob_id(p::FunctionCode::kHeartbeat, sys::kSupervisorNodeId));
  l.add(p::cob_id(p::FunctionCode::kSdoRx, controller_node_id));  // its SDO server
  return l;
}

}  // namespace dservo::buslink
