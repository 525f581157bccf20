#include "dservo/protocol/emcy.hpp"

namespace dservo::protocol::emcy {

uint8_t error_register_bits(uint16_t error_code) {
  if (error_code == code::kNoError) return 0;
  uint8_t r = reg::kGeneric;
  const uint16_t cls = static_cast<uint16_t>(error_code >> 12);
  const uint16_t sub = static_cast<uint16_t>(error_code >> 8);
  if (cls == 0x2u) r = static_cast<uint8_t>(r | reg::kCurrent);
  if (cls == 0x3u) r = static_cast<uint8_t>(r | reg::kVoltage);
  if (cls == 0x4u) r = static_cast<uint8_t>(r | reg::kTemperature);
  if (sub == 0x81u || sub == 0x82u) r = static_cast<uint8_t>(r | reg::kCommunication);
  if (sub == 0x86u) r = static_cast<uint8_t>(r | reg::kDeviceProfile);
  if (sub == 0xFFu) r = static_cast<uint8_t>(r | reg::kManufacturer);
  return r;
}

bool encode_emcy(uint8_t node_id, const Emergency& e, Frame& out) {
  if (!is_valid_node_id(node_id)) return false;
  Frame f;
  f.id = cob_id(FunctionCode::kEmcy, node_id);
  f.len = 8;
  bytes::put_u16(f.data, 0, e.error_code);
  f.data[2] = static_cast<uint8_t>(e.error_register & ~reg::kReserved);
  for (std::size_t i = 0; i < e.manufacturer.size(); ++i) f.data[3 + i] = e.manufacturer[i];
  out = f;
  return true;
}

bool decode_emcy(const Frame& f, uint8_t& node_id, Emergency& out) {
  CobIdParts p;
  if (!split_cob_id(f.id, p) || p.function != FunctionCode::kEmcy || f.len != 8) return false;
  // Bit 6 of the error register is reserved (always 0, CiA 301): a frame with it set is
  // malformed and refused, so that every accepted frame re-encodes to the same bytes.
  if ((f.data[2] & reg::kReserved) != 0) return false;
  Emergency e;
  e.error_code = bytes::get_u16(f.data, 0);
  e.error_register = f.data[2];
  for (std::size_t i = 0; i < e.manufacturer.size(); ++i) e.manufacturer[i] = f.data[3 + i];
  node_id = p.node_id;
  out = e;
  return true;
}

}  // namespace dservo::protocol::emcy
