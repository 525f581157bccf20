// Model files: the shipped ones load with their sources' values; every kind of bad file is
// refused with a message naming the file, the line, the field and the allowed range.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "dservo/sim/model.hpp"
#include "kdl_reference.hpp"

namespace dservo::sim {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A copy of textbook-2link.yaml where the n-th line containing `needle` is replaced by
// `replacement` (empty: deleted); remembers that line's number (1-based).
struct EditedFile {
  EditedFile(const std::string& file_name, const std::string& needle,
             const std::string& replacement, int occurrence = 1) {
    std::istringstream in(read_text(test::model_path("textbook-2link.yaml")));
    std::ostringstream out;
    std::string text_line;
    int number = 0, seen = 0;
    while (std::getline(in, text_line)) {
      ++number;
      if (text_line.find(needle) != std::string::npos && ++seen == occurrence) {
        this->line = number;
        const auto indent = text_line.find_first_not_of(' ');
        if (!replacement.empty()) out << text_line.substr(0, indent) << replacement << "\n";
        continue;
      }
      out << text_line << "\n";
    }
    path = ::testing::TempDir() + file_name;
    std::ofstream(path) << out.str();
  }
  std::string path;
  int line = 0;
};

std::string error_of(const std::string& path) {
  try {
    (void)load_model_file(path);
  } catch (const ModelError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ModelFile, ShippedModelsLoadWithTheirSourceValues) {
  const ArmModel puma = load_model_file(test::model_path("puma560.yaml"));
  ASSERT_EQ(puma.dof(), 6);
  EXPECT_DOUBLE_EQ(puma.joints[0].drive.gear_ratio, -62.6111);  // Corke's sign kept
  EXPECT_DOUBLE_EQ(puma.joints[1].link.mass_kg, 17.4);
  EXPECT_DOUBLE_EQ(puma.joints[1].link.com_m.x(), -0.3638);
  EXPECT_DOUBLE_EQ(puma.joints[5].drive.rotor_inertia_kg_m2, 33e-6);
  EXPECT_EQ(puma.joints[0].drive.velocity_source, VelocitySource::kEncoder);
  EXPECT_EQ(puma.joints[3].drive.carrier_link, 3);  // default: on the preceding link
  const ArmModel two = load_model_file(test::model_path("textbook-2link.yaml"));
  EXPECT_EQ(two.joints[1].drive.carrier_link, 1);
  EXPECT_DOUBLE_EQ(two.joints[1].drive.motor_mass_kg, 5.0);
  EXPECT_DOUBLE_EQ(two.payload.mass_kg, 0.0);
  const ArmModel loaded = load_model_file(test::model_path("textbook-2link-payload.yaml"));
  EXPECT_DOUBLE_EQ(loaded.payload.mass_kg, 10.0);
}

TEST(ModelFile, OutOfRangeValueNamesFileLineFieldAndRange) {
  const EditedFile f("bad-ra.yaml", "R_a_ohm", "R_a_ohm: -1");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].drive.R_a_ohm = -1: must be in (0, 100000]");
}

TEST(ModelFile, UnknownKeyIsAnError) {
  const EditedFile f("typo.yaml", "viscous_Nm_s_rad", "viscous_Nm_srad: 0.01", 2);
  const std::string e = error_of(f.path);
  EXPECT_NE(e.find(f.path + ":" + std::to_string(f.line) +
                   ": joints[1].drive.viscous_Nm_srad: "
                   "unknown key"),
            std::string::npos)
      << e;
}

TEST(ModelFile, MissingRequiredFieldNamesFieldAndRange) {
  const EditedFile f("missing.yaml", "k_t_Nm_A", "", 2);
  const std::string e = error_of(f.path);
  EXPECT_NE(e.find(f.path + ":"), std::string::npos) << e;
  EXPECT_NE(e.find("joints[1].drive.k_t_Nm_A: missing (required, must be in (0, 100000])"),
            std::string::npos)
      << e;
}

TEST(ModelFile, NonNumberIsRefusedWithTheRule) {
  const EditedFile f("nan.yaml", "k_v_V_s_rad", "k_v_V_s_rad: fast");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].drive.k_v_V_s_rad = fast: must be a number, "
                                  "must be in (0, 100000]");
}

TEST(ModelFile, GearRatioBelowOneIsRefusedButNegativeIsAllowed) {
  const EditedFile small("gear.yaml", "gear_ratio", "gear_ratio: 0.5");
  EXPECT_EQ(error_of(small.path),
            small.path + ":" + std::to_string(small.line) +
                ": joints[0].drive.gear_ratio = 0.5: must be nonzero with |k_r| in [1, 10000] "
                "(sign = direction)");
  const EditedFile negative("gear-neg.yaml", "gear_ratio", "gear_ratio: -100.0");
  EXPECT_DOUBLE_EQ(load_model_file(negative.path).joints[0].drive.gear_ratio, -100.0);
}

TEST(ModelFile, UnknownVelocitySourceListsTheChoices) {
  const EditedFile f("vel.yaml", "velocity_source", "velocity_source: resolver");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].drive.velocity_source = resolver: must be one "
                                  "of: tachometer, encoder");
}

TEST(ModelFile, NonPhysicalInertiaIsRefused) {
  const EditedFile f("inertia.yaml", "inertia_kg_m2",
                     "inertia_kg_m2: {xx: 1.0, yy: 10.0, zz: -10.0}");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].link.inertia_kg_m2: must be a symmetric positive "
                                  "semidefinite inertia tensor (eigenvalues >= 0)");
}

TEST(ModelFile, MotorCarriedByALaterLinkIsRefused) {
  const EditedFile f("carrier.yaml", "carrier_link: 1", "carrier_link: 2");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[1].drive.carrier_link = 2: must be in [0, 1]");
}

TEST(ModelFile, NonIntegerEncoderResolutionIsRefused) {
  const EditedFile f("cpr.yaml", "encoder_cpr", "encoder_cpr: 100.5");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].drive.encoder_cpr = 100.5: must be an integer, "
                                  "must be in [1, 1073741824]");
}

TEST(ModelFile, InvertedJointLimitsAreRefused) {
  const EditedFile f("limits.yaml", "limits_rad", "limits_rad: [1.0, -1.0]");
  EXPECT_EQ(error_of(f.path), f.path + ":" + std::to_string(f.line) +
                                  ": joints[0].limits_rad = [1, -1]: must have min < max");
}

TEST(ModelFile, YamlSyntaxErrorNamesTheLine) {
  const EditedFile f("syntax.yaml", "R_a_ohm", "R_a_ohm: [10.0");
  const std::string e = error_of(f.path);
  EXPECT_EQ(e.rfind(f.path + ":", 0), 0u) << e;
  EXPECT_NE(e.find("YAML syntax error"), std::string::npos) << e;
}

TEST(ModelFile, MissingFileIsReported) {
  EXPECT_EQ(error_of("/nonexistent/arm.yaml"),
            "/nonexistent/arm.yaml: cannot open the model file: no such file");
}

TEST(ModelFile, ModelBuiltInCodeIsValidatedByTheSameRules) {
  ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  m.source = "code";
  m.joints[1].drive.I_max_A = 0.0;
  try {
    validate_model(m);
    FAIL() << "no error";
  } catch (const ModelError& e) {
    EXPECT_STREQ(e.what(), "code: joints[1].drive.I_max_A = 0: must be in (0, 100000]");
  }
}

}  // namespace
}  // namespace dservo::sim

namespace dservo::sim {
namespace {

std::string string_error_of(const std::string& text) {
  try {
    (void)load_model_string(text, "m.yaml");
  } catch (const ModelError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("foreign exception: ") + e.what();
  }
  return "(no error)";
}

TEST(ModelFileInput, DirectoryAndMissingFileAreNamed) {
  const std::string dir = ::testing::TempDir();
  EXPECT_NE(error_of(dir).find(dir + ": is a directory, not a model file"), std::string::npos)
      << error_of(dir);
  EXPECT_NE(error_of(dir + "/none.yaml").find("none.yaml: cannot open the model file: no such file"),
            std::string::npos);
  const std::string long_name = dir + "/" + std::string(5000, 'm') + ".yaml";
  EXPECT_NE(error_of(long_name).find("File name too long"), std::string::npos) << error_of(long_name);
}

TEST(ModelFileInput, DuplicateAndComplexKeysAreRefusedWithTheirLine) {
  const std::string text = read_text(test::model_path("textbook-2link.yaml"));
  const std::string dup = "name: first\n" + text;
  const std::string e = string_error_of(dup);
  EXPECT_NE(e.find("m.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find(": name: duplicate key (first given on line 1)"), std::string::npos) << e;
  const std::string cx = string_error_of(text + "? [a, b]\n: 1\n");
  EXPECT_NE(cx.find("(key): a key must be a plain name"), std::string::npos) << cx;
  EXPECT_EQ(cx.find("foreign exception"), std::string::npos) << cx;
}

// A key may hold any byte (a double-quoted "\0" is a NUL): quoted printably in the message.
TEST(ModelFileInput, KeysWithNonPrintableBytesAreQuotedPrintably) {
  const std::string text = read_text(test::model_path("textbook-2link.yaml"));
  const std::string e = string_error_of("\"a\\0\\x1B\": 1\n" + text);
  EXPECT_NE(e.find("a\\x00\\x1B: unknown key"), std::string::npos) << e;
  for (char ch : e) EXPECT_TRUE(static_cast<unsigned char>(ch) >= 0x20 && static_cast<unsigned char>(ch) < 0x7F) << e;
}

}  // namespace
}  // namespace dservo::sim
