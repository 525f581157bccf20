// The model reader (host_sim/src/model.cpp, load_model_string): any text is a model that
// validate_model accepts, or a ModelError naming the file, the line and the field
// (model.hpp's contract). Any other exception escaping is a finding.
#include "dservo/sim/model.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const dservo::sim::ArmModel m = dservo::sim::load_model_string(text, "m.yaml");
    FUZZ_CHECK(m.dof() >= 1 && m.dof() <= 6, "dof %d", m.dof());
    dservo::sim::validate_model(m);  // throws (a finding) if a value is out of its rule
    for (const auto& j : m.joints) FUZZ_CHECK(j.q_min_rad < j.q_max_rad, "limits");
  } catch (const dservo::sim::ModelError& e) {
    const std::string msg = e.what();
    FUZZ_CHECK(dservo::fuzz::names_file_line_field(msg, "m.yaml"), "error without file:line: %s", msg.c_str());
  }
  return 0;
}
