#include "dservo/buslink/filters.hpp"

#include "dservo/protocol/frame.hpp"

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

}  // namespace dservo::buslink
