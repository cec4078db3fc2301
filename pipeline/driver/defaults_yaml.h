// `recon defaults`: every key of job/sessions/stages with type, default, unit and meaning, as
// commented YAML (config/defaults.yaml is this text; tests/unit/config_defaults_test.cc keeps the
// two equal).
#pragma once

#include <string>

namespace recon {

std::string DefaultsYaml();

}  // namespace recon
