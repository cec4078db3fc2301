// config/defaults.yaml is what `recon defaults` prints from the option structs, and it lists every
// stage of the stage table.
#include <yaml-cpp/yaml.h>

#include "pipeline/driver/defaults_yaml.h"
#include "pipeline/stage/stage_table.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

TEST(Defaults, ConfigDefaultsYamlMatchesTheOptionStructs) {
  const std::string file = std::string(RECON_SOURCE_DIR) + "/config/defaults.yaml";
  const std::string want = DefaultsYaml();
  EXPECT_EQ(testing::ReadText(file), want) << "config/defaults.yaml is stale: run `make defaults`";
  const YAML::Node n = YAML::Load(want);  // and it is valid YAML with the four top-level keys
  ASSERT_TRUE(n["schema_version"] && n["job"] && n["sessions"] && n["stages"]);
  ASSERT_EQ(n["stages"].size(), StageTable().size());
  size_t i = 0;
  for (const auto& kv : n["stages"]) EXPECT_EQ(kv.first.as<std::string>(), StageTable()[i++].name);
}

}  // namespace
}  // namespace recon
