#include "dservo/protocol/sdo.hpp"

namespace dservo::protocol::sdo {
namespace {

// Command specifier bytes (CiA 301). Expedited, size indicated: bits 3..2 = 4 - size.
constexpr uint8_t kCsUploadRequest = 0x40u;      // ccs = 2
constexpr uint8_t kCsDownloadExpedited = 0x23u;  // ccs = 1, e = 1, s = 1, n = 0
constexpr uint8_t kCsDownloadNoSize = 0x22u;     // ccs = 1, e = 1, s = 0: size not indicated
constexpr uint8_t kCsUploadNoSize = 0x42u;       // scs = 2, e = 1, s = 0
constexpr uint8_t kCsUploadExpedited = 0x43u;    // scs = 2, e = 1, s = 1, n = 0
constexpr uint8_t kCsDownloadResponse = 0x60u;   // scs = 3
constexpr uint8_t kCsAbort = 0x80u;              // cs = 4

uint8_t size_bits(uint8_t size) {
  return static_cast<uint8_t>((4u - size) << 2);
}

Frame base(uint32_t id, uint8_t cs, uint16_t index, uint8_t sub, uint32_t data) {
  Frame f;
  f.id = id;
  f.len = 8;
  f.data[0] = cs;
  bytes::put_u16(f.data, 1, index);
  f.data[3] = sub;
  bytes::put_u32(f.data, 4, data);
  return f;
}

// Zero the bytes beyond `size` so frames carry no stray data.
uint32_t mask_to_size(uint32_t data, uint8_t size) {
  return size >= 4 ? data : (data & ((1u << (8u * size)) - 1u));
}

bool fill_common(const Frame& f, Message& m) {
  m.index = bytes::get_u16(f.data, 1);
  m.subindex = f.data[3];
  m.data = bytes::get_u32(f.data, 4);
  return true;
}

}  // namespace

bool encode_request(uint8_t node_id, const Message& m, Frame& out) {
  if (!is_valid_node_id(node_id)) return false;
  const uint32_t id = cob_id(FunctionCode::kSdoRx, node_id);
  switch (m.kind) {
    case Kind::kUploadRequest:
      out = base(id, kCsUploadRequest, m.index, m.subindex, 0);
      return true;
    case Kind::kDownloadRequest:
      if (m.size > 4) return false;
      if (m.size == 0) {  // size not indicated: the four data bytes, the object's size decides
        out = base(id, kCsDownloadNoSize, m.index, m.subindex, m.data);
        return true;
      }
      out = base(id, static_cast<uint8_t>(kCsDownloadExpedited | size_bits(m.size)), m.index,
                 m.subindex, mask_to_size(m.data, m.size));
      return true;
    case Kind::kAbort:
      out = base(id, kCsAbort, m.index, m.subindex, m.data);
      return true;
    default:
      return false;
  }
}

bool encode_response(uint8_t node_id, const Message& m, Frame& out) {
  if (!is_valid_node_id(node_id)) return false;
  const uint32_t id = cob_id(FunctionCode::kSdoTx, node_id);
  switch (m.kind) {
    case Kind::kUploadResponse:
      if (m.size > 4) return false;
      if (m.size == 0) {
        out = base(id, kCsUploadNoSize, m.index, m.subindex, m.data);
        return true;
      }
      out = base(id, static_cast<uint8_t>(kCsUploadExpedited | size_bits(m.size)), m.index,
                 m.subindex, mask_to_size(m.data, m.size));
      return true;
    case Kind::kDownloadResponse:
      out = base(id, kCsDownloadResponse, m.index, m.subindex, 0);
      return true;
    case Kind::kAbort:
      out = base(id, kCsAbort, m.index, m.subindex, m.data);
      return true;
    default:
      return false;
  }
}

DecodeStatus decode_request(uint8_t node_id, const Frame& f, Message& out) {
  if (!is_valid_node_id(node_id) || f.id != cob_id(FunctionCode::kSdoRx, node_id)) {
    return DecodeStatus::kWrongId;
  }
  if (f.len != 8) return DecodeStatus::kWrongLength;
  const uint8_t cs = f.data[0];
  const uint8_t ccs = static_cast<uint8_t>(cs >> 5);
  Message m;
  fill_common(f, m);
  if (ccs == 2u) {  // initiate upload
    if ((cs & 0x1Fu) != 0) return DecodeStatus::kInvalid;
    m.kind = Kind::kUploadRequest;
    m.data = 0;
  } else if (ccs == 1u) {  // initiate download
    const bool expedited = (cs & 0x02u) != 0;
    const bool size_indicated = (cs & 0x01u) != 0;
    if (!expedited) return DecodeStatus::kUnsupported;     // segmented
    if ((cs & 0x10u) != 0) return DecodeStatus::kInvalid;  // reserved bit
    if (!size_indicated && (cs & 0x0Cu) != 0) return DecodeStatus::kInvalid;  // n without s
    m.kind = Kind::kDownloadRequest;
    // Expedited without size indication: size 0 = "the object's own size" (CiA 301 allows it).
    m.size = size_indicated ? static_cast<uint8_t>(4u - ((cs >> 2) & 0x03u)) : 0u;
    if (m.size != 0) m.data = mask_to_size(m.data, m.size);
  } else if (ccs == 4u) {
    if ((cs & 0x1Fu) != 0) return DecodeStatus::kInvalid;  // an abort is exactly 0x80
    m.kind = Kind::kAbort;
  } else if (ccs == 0u || ccs == 3u || ccs == 5u || ccs == 6u) {
    return DecodeStatus::kUnsupported;  // segments, block transfers
  } else {
    return DecodeStatus::kInvalid;
  }
  out = m;
  return DecodeStatus::kOk;
}

DecodeStatus decode_response(uint8_t node_id, const Frame& f, Message& out) {
  if (!is_valid_node_id(node_id) || f.id != cob_id(FunctionCode::kSdoTx, node_id)) {
    return DecodeStatus::kWrongId;
  }
  if (f.len != 8) return DecodeStatus::kWrongLength;
  const uint8_t cs = f.data[0];
  const uint8_t scs = static_cast<uint8_t>(cs >> 5);
  Message m;
  fill_common(f, m);
  if (scs == 2u) {
    if ((cs & 0x02u) == 0) return DecodeStatus::kUnsupported;  // segmented upload
    if ((cs & 0x10u) != 0) return DecodeStatus::kInvalid;      // reserved bit
    const bool size_indicated = (cs & 0x01u) != 0;
    if (!size_indicated && (cs & 0x0Cu) != 0) return DecodeStatus::kInvalid;  // n without s
    m.kind = Kind::kUploadResponse;
    // Size not indicated: size 0, the four data bytes as sent (the object's size decides).
    m.size = size_indicated ? static_cast<uint8_t>(4u - ((cs >> 2) & 0x03u)) : 0u;
    if (m.size != 0) m.data = mask_to_size(m.data, m.size);
  } else if (scs == 3u) {
    if ((cs & 0x1Fu) != 0) return DecodeStatus::kInvalid;  // exactly 0x60
    m.kind = Kind::kDownloadResponse;
    m.data = 0;
  } else if (scs == 4u) {
    if ((cs & 0x1Fu) != 0) return DecodeStatus::kInvalid;  // exactly 0x80
    m.kind = Kind::kAbort;
  } else if (scs == 0u || scs == 1u || scs == 5u || scs == 6u) {
    return DecodeStatus::kUnsupported;
  } else {
    return DecodeStatus::kInvalid;
  }
  out = m;
  return DecodeStatus::kOk;
}

uint32_t check_write(const od::Entry& e, uint8_t size, uint32_t raw) {
  if (e.access == od::Access::kRo || e.access == od::Access::kConst) {
    return abort_code::kReadOnly;
  }
  const uint8_t need = od::size_bytes(e.type);
  if (size == 0) {  // size not indicated: take the object's size from the 4 data bytes
    size = need;
    raw = mask_to_size(raw, need);
  }
  if (size > need) return abort_code::kLengthTooHigh;
  if (size < need) return abort_code::kLengthTooLow;
  const int64_t v = od::value_from_raw(e.type, raw);
  if (v > e.max) return abort_code::kValueTooHigh;
  if (v < e.min) return abort_code::kValueTooLow;
  if (!od::value_allowed(e, v)) return abort_code::kValueRange;
  return abort_code::kNone;
}

namespace {

// The common server. `state` nullptr: no device-state rule (the historic drive server).
bool serve_impl(uint8_t node_id, const od::Table& table, int64_t* values,
                const od::DeviceState* state, const Frame& request, Frame& response,
                int* written) {
  if (written != nullptr) *written = -1;
  if (!is_valid_node_id(node_id) || request.id != cob_id(FunctionCode::kSdoRx, node_id)) {
    return false;
  }
  Message req;
  const DecodeStatus ds = decode_request(node_id, request, req);
  const uint16_t index = request.len >= 3 ? bytes::get_u16(request.data, 1) : 0;
  const uint8_t sub = request.len >= 4 ? request.data[3] : 0;
  auto abort_with = [&](uint32_t code) {
    return encode_response(node_id, Message{Kind::kAbort, index, sub, 0, code}, response);
  };
  if (ds == DecodeStatus::kWrongLength) return abort_with(abort_code::kGeneral);
  if (ds == DecodeStatus::kUnsupported || ds == DecodeStatus::kInvalid) {
    return abort_with(abort_code::kInvalidCommandSpecifier);
  }
  if (ds != DecodeStatus::kOk) return false;
  if (req.kind == Kind::kAbort) return false;  // the client gave up: no answer

  bool index_exists = false;
  const int i = od::find_entry(table, req.index, req.subindex, &index_exists);
  if (i < 0) {
    return abort_with(index_exists ? abort_code::kSubindexDoesNotExist
                                   : abort_code::kObjectDoesNotExist);
  }
  const std::size_t at = static_cast<std::size_t>(i);
  const od::Entry& e = table.entries[at];
  int64_t& slot = values[at];

  if (req.kind == Kind::kUploadRequest) {
    if (e.access == od::Access::kWo) return abort_with(abort_code::kWriteOnly);
    return encode_response(node_id,
                           Message{Kind::kUploadResponse, req.index, req.subindex,
                                   od::size_bytes(e.type), od::raw_from_value(e.type, slot)},
                           response);
  }
  uint32_t code;
  if (state != nullptr) {
    code = check_write(table, values, at, *state, req.size, req.data);
  } else {
    code = check_write(e, req.size, req.data);
  }
  if (code != abort_code::kNone) return abort_with(code);
  const uint8_t size = req.size == 0 ? od::size_bytes(e.type) : req.size;
  slot = od::value_from_raw(e.type, mask_to_size(req.data, size));
  if (written != nullptr) *written = i;
  return encode_response(node_id, Message{Kind::kDownloadResponse, req.index, req.subindex, 0, 0},
                         response);
}

}  // namespace

uint32_t check_write(const od::Table& table, const int64_t* values, std::size_t entry,
                     od::DeviceState state, uint8_t size, uint32_t raw) {
  if (entry >= table.count) return abort_code::kObjectDoesNotExist;
  const od::Entry& e = table.entries[entry];
  if (e.access == od::Access::kRo || e.access == od::Access::kConst) {
    return abort_code::kReadOnly;
  }
  if (e.access == od::Access::kRww) return abort_code::kCannotStore;
  const uint8_t need = od::size_bytes(e.type);
  if (size == 0) {
    size = need;
    raw = mask_to_size(raw, need);
  }
  if (size > need) return abort_code::kLengthTooHigh;
  if (size < need) return abort_code::kLengthTooLow;
  if ((e.writable_in & od::state_bit(state)) == 0) return abort_code::kDeviceState;
  const int64_t v = od::value_from_raw(e.type, raw);
  if (v > e.max) return abort_code::kValueTooHigh;
  if (v < e.min) return abort_code::kValueTooLow;
  if (table.rule != nullptr) return table.rule(table, values, entry, v);
  return abort_code::kNone;
}

bool serve(uint8_t node_id, const od::Table& table, int64_t* values, od::DeviceState state,
           const Frame& request, Frame& response, int* written) {
  return serve_impl(node_id, table, values, &state, request, response, written);
}

bool serve(uint8_t node_id, od::Store& store, od::DeviceState state, const Frame& request,
           Frame& response) {
  return serve_impl(node_id, od::drive_table(), store.values.data(), &state, request, response,
                    nullptr);
}

bool serve(uint8_t node_id, od::Store& store, const Frame& request, Frame& response) {
  return serve_impl(node_id, od::drive_table(), store.values.data(), nullptr, request, response,
                    nullptr);
}

}  // namespace dservo::protocol::sdo
