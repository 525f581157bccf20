// EMCY frames: every accepted frame comes from a valid node, has the reserved register bit 6
// clear and re-encodes to the same bytes; the register an error code implies never sets bit 6
// and has the generic bit exactly when there is an error.
#include "dservo/protocol/emcy.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;
namespace emcy = dp::emcy;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  while (!in.empty()) {
    const uint8_t how = in.u8();
    dp::Frame f = in.frame();
    if (how & 1) f.id = 0x080u + (f.id & 0x7Fu);
    if (how & 2) f.len = 8;
    uint8_t node = 0;
    emcy::Emergency e;
    if (emcy::decode_emcy(f, node, e)) {
      FUZZ_CHECK(dp::is_valid_node_id(node) && f.id == 0x080u + node && f.len == 8, "emcy id");
      FUZZ_CHECK((e.error_register & emcy::reg::kReserved) == 0, "reserved bit accepted");
      dp::Frame g;
      FUZZ_CHECK(emcy::encode_emcy(node, e, g) && g == f, "emcy round trip");
    }
    const uint16_t code = dp::bytes::get_u16(f.data, 0);
    const uint8_t reg = emcy::error_register_bits(code);
    FUZZ_CHECK((reg & emcy::reg::kReserved) == 0, "register bits of %04x set bit 6", code);
    FUZZ_CHECK(((reg & emcy::reg::kGeneric) != 0) == (code != 0), "generic bit of %04x", code);
    emcy::Emergency mine{code, reg, {}};
    dp::Frame g;
    if (emcy::encode_emcy(static_cast<uint8_t>(f.data[2]), mine, g)) {
      uint8_t n2 = 0;
      emcy::Emergency back;
      FUZZ_CHECK(emcy::decode_emcy(g, n2, back) && back.error_code == code && back.error_register == reg,
                 "encoded emcy does not decode");
    }
  }
  return 0;
}
