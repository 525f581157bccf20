// SDO request and response frames, and the drive's server (sdo::serve) on its object
// dictionary. Accepted frames re-encode to the same bytes up to the bytes a frame leaves
// undefined (README "Reserved values"); the server answers every request for its node with a
// response that decodes, and never stores a value outside an entry's range.
#include "dservo/protocol/object_dictionary.hpp"
#include "dservo/protocol/sdo.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;
namespace sdo = dp::sdo;
namespace od = dp::od;

namespace {
dp::Frame defined_part(const dp::Frame& f, const sdo::Message& m) {
  dp::Frame g = f;
  const bool no_data = m.kind == sdo::Kind::kUploadRequest || m.kind == sdo::Kind::kDownloadResponse;
  const std::size_t keep = no_data ? 0 : (m.size == 0 ? 4 : m.size);
  for (std::size_t i = 4 + keep; i < 8; ++i) g.data[i] = 0;
  return g;
}
void check_store(const od::Store& s) {
  for (std::size_t i = 0; i < od::kEntryCount; ++i) {
    const od::Entry& e = od::entries()[i];
    FUZZ_CHECK(s.values[i] >= e.min && s.values[i] <= e.max, "0x%04x:%d out of range", e.index, e.subindex);
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  const uint8_t node = static_cast<uint8_t>(1 + in.u8() % 127);
  od::Store store;
  od::reset_to_defaults(store);
  while (!in.empty()) {
    const uint8_t how = in.u8();
    dp::Frame f = in.frame();
    if ((how & 3) == 1) f.id = 0x600u + node;
    if ((how & 3) == 2) f.id = 0x580u + node;
    if (how & 4) f.len = 8;
    if (how & 8) {  // an index and subindex of the dictionary, to reach the server's checks
      const od::Entry& e = od::entries()[in.u8() % od::kEntryCount];
      dp::bytes::put_u16(f.data, 1, e.index);
      f.data[3] = e.subindex;
    }
    sdo::Message m;
    if (sdo::decode_request(node, f, m) == sdo::DecodeStatus::kOk) {
      FUZZ_CHECK(f.id == 0x600u + node && f.len == 8 && m.size <= 4, "request");
      dp::Frame g;
      FUZZ_CHECK(sdo::encode_request(node, m, g) && g == defined_part(f, m), "request round trip cs %02x", f.data[0]);
    }
    if (sdo::decode_response(node, f, m) == sdo::DecodeStatus::kOk) {
      FUZZ_CHECK(f.id == 0x580u + node && f.len == 8 && m.size <= 4, "response");
      dp::Frame g;
      FUZZ_CHECK(sdo::encode_response(node, m, g) && g == defined_part(f, m), "response round trip cs %02x", f.data[0]);
    }
    dp::Frame resp;
    const bool answered = sdo::serve(node, store, f, resp);
    FUZZ_CHECK(!answered || f.id == 0x600u + node, "answered a frame for another node");
    if (answered) {
      sdo::Message r;
      FUZZ_CHECK(sdo::decode_response(node, resp, r) == sdo::DecodeStatus::kOk, "server response does not decode");
      sdo::Message q;
      if (sdo::decode_request(node, f, q) == sdo::DecodeStatus::kOk && q.kind == sdo::Kind::kDownloadRequest &&
          r.kind == sdo::Kind::kDownloadResponse) {
        int64_t v = 0;
        FUZZ_CHECK(od::get(store, q.index, q.subindex, v), "written object missing");
        const int i = od::find_entry(q.index, q.subindex);
        const od::Entry& e = od::entries()[static_cast<std::size_t>(i)];
        FUZZ_CHECK(od::value_allowed(e, v), "stored a value the entry does not allow");
      }
    }
    check_store(store);
  }
  return 0;
}
