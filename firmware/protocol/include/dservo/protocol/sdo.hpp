// CiA 301 SDO, expedited transfers only (values of 1..4 bytes): the controller (client) reads
// and writes drive parameters between cycles; the drive (server) answers from its object
// dictionary. Segmented and block transfers are not implemented and answered with abort
// 0x05040001 (command specifier not valid).
//
// Frames, DLC 8 always: byte 0 command specifier, bytes 1-2 index (little-endian), byte 3
// subindex, bytes 4-7 data (or abort code).
//   client -> server, COB-ID 0x600 + node:  0x40 upload request (read);
//       0x23/0x27/0x2B/0x2F expedited download (write) of 4/3/2/1 bytes
//   server -> client, COB-ID 0x580 + node:  0x43/0x47/0x4B/0x4F upload response of 4/3/2/1
//       bytes; 0x60 download response; 0x80 abort (both directions)
#pragma once

#include <cstdint>

#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/object_dictionary.hpp"

namespace dservo::protocol::sdo {

// Abort codes (CiA 301).
namespace abort_code {
inline constexpr uint32_t kNone = 0u;
inline constexpr uint32_t kToggleBit = 0x05030000u;
inline constexpr uint32_t kTimeout = 0x05040000u;
inline constexpr uint32_t kInvalidCommandSpecifier = 0x05040001u;
inline constexpr uint32_t kOutOfMemory = 0x05040005u;
inline constexpr uint32_t kUnsupportedAccess = 0x06010000u;
inline constexpr uint32_t kWriteOnly = 0x06010001u;  // attempt to read a write-only object
inline constexpr uint32_t kReadOnly = 0x06010002u;   // attempt to write a read-only object
inline constexpr uint32_t kObjectDoesNotExist = 0x06020000u;
inline constexpr uint32_t kNotMappable = 0x06040041u;
inline constexpr uint32_t kParameterIncompatible = 0x06040043u;
inline constexpr uint32_t kHardwareError = 0x06060000u;
inline constexpr uint32_t kLengthMismatch = 0x06070010u;
inline constexpr uint32_t kLengthTooHigh = 0x06070012u;
inline constexpr uint32_t kLengthTooLow = 0x06070013u;
inline constexpr uint32_t kSubindexDoesNotExist = 0x06090011u;
inline constexpr uint32_t kValueRange = 0x06090030u;  // invalid value (value range exceeded)
inline constexpr uint32_t kValueTooHigh = 0x06090031u;
inline constexpr uint32_t kValueTooLow = 0x06090032u;
inline constexpr uint32_t kMaxLessThanMin = 0x06090036u;  // maximum value is less than minimum
inline constexpr uint32_t kGeneral = 0x08000000u;
inline constexpr uint32_t kCannotStore = 0x08000020u;  // data cannot be transferred or stored
                                                       // (here: an RPDO-only object, kRww)
inline constexpr uint32_t kLocalControl = 0x08000021u;  // data cannot be transferred or stored
                                                        // because of local control
inline constexpr uint32_t kDeviceState = 0x08000022u;  // not in the present device state
}  // namespace abort_code

enum class Kind : uint8_t {
  kUploadRequest,     // client: read
  kDownloadRequest,   // client: write, expedited
  kUploadResponse,    // server: value, expedited
  kDownloadResponse,  // server: write done
  kAbort,             // either side
};

struct Message {
  Kind kind = Kind::kUploadRequest;
  uint16_t index = 0;
  uint8_t subindex = 0;
  uint8_t size = 0;   // 1..4 data bytes for download request / upload response, else 0;
                      // 0 there: size not indicated (command specifier 0x22 / 0x42), the
                      // four data bytes as sent, the object's own size decides
  uint32_t data = 0;  // little-endian value, or the abort code for kAbort
};

// Encoders (false for invalid node id or size above 4; size 0 encodes "not indicated").
//
// Round trip (decode_request / decode_response, then the encoder of the same direction): the
// same bytes, except the bytes a frame does not define, which the decoder ignores and the
// encoder writes as 0: bytes 4..7 of an upload request and of a download response, and the
// data bytes beyond the indicated size. Reserved bits of the command specifier are refused
// (kInvalid): bit 4 of an expedited download or upload response, the size bits n without the
// size indicator s, and bits 0..4 of an abort (0x80) and of a download response (0x60).
bool encode_request(uint8_t node_id, const Message& m, Frame& out);   // COB-ID 0x600 + node
bool encode_response(uint8_t node_id, const Message& m, Frame& out);  // COB-ID 0x580 + node

enum class DecodeStatus : uint8_t {
  kOk,
  kWrongId,
  kWrongLength,
  kUnsupported,  // a valid SDO frame this subset does not implement (segmented, block)
  kInvalid,      // not a valid command specifier for the direction
};
DecodeStatus decode_request(uint8_t node_id, const Frame& f, Message& out);
DecodeStatus decode_response(uint8_t node_id, const Frame& f, Message& out);

// Server: answer one request frame against the table and store. Writes to the store only on
// success; every failure is an abort with the CiA 301 code: unknown index 0x06020000, unknown
// subindex 0x06090011, write to RO/CONST 0x06010002, read of WO 0x06010001, size mismatch
// 0x06070010/12/13, value outside range 0x06090031 (too high) / 0x06090032 (too low), value in
// range but not allowed (0x6060 modes) 0x06090030, segmented/block 0x05040001.
// Returns false if the request frame is not for this node (no answer at all, as on a bus).
bool serve(uint8_t node_id, od::Store& store, const Frame& request, Frame& response);

// The abort (or kNone) a write of `raw` with `size` bytes (0 = not indicated) would get.
uint32_t check_write(const od::Entry& e, uint8_t size, uint32_t raw);

// --- One server for any table (the drive's, the joint controller's) ---------------------------
// The same answers as above, plus: a write of a kRww object (process data, RPDO only) aborts
// with 0x08000020; a write in a device state the entry's writable_in mask excludes aborts with
// 0x08000022; the table's rule is applied after min/max (its abort code, e.g. 0x06040043
// "general parameter incompatibility" for a period that does not divide the SYNC overflow).
// Order of the checks: access, length, device state, range, rule.
uint32_t check_write(const od::Table& table, const int64_t* values, std::size_t entry,
                     od::DeviceState state, uint8_t size, uint32_t raw);
// Serves one request against `table` and its `values` (table.count of them). Writes a value
// only on success; `written` (if given) is set to the entry index written, or -1. Returns false
// if the request frame is not for this node (no answer).
bool serve(uint8_t node_id, const od::Table& table, int64_t* values, od::DeviceState state,
           const Frame& request, Frame& response, int* written = nullptr);
// The drive's table with device-state rules (the four-argument serve above checks no state).
bool serve(uint8_t node_id, od::Store& store, od::DeviceState state, const Frame& request,
           Frame& response);

}  // namespace dservo::protocol::sdo
