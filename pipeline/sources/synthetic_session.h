// A job session with `source: synthetic`: its `synthetic:` options are bound here, and the
// session's TUM folder is rendered (sources/synthetic.h) unless a complete one rendered from the
// same options is already there (marker file synthetic.yaml holding their digest, written last).
#pragma once

#include <string>
#include <vector>

#include "pipeline/config/job.h"
#include "pipeline/config/options.h"

namespace recon {

// Field tables of the synthetic options (config/options.h Visit convention).
struct SyntheticOptions;
// Every key of a session's synthetic section, for config/defaults.yaml.
std::vector<OptionRow> SyntheticOptionRows();
// Binds session.synthetic (throws ConfigError naming sessions.<name>.synthetic.<key>).
SyntheticOptions SyntheticOptionsFromSession(const JobSpec& job, const SessionSpec& session);

// Resolved options of session.synthetic as YAML text (throws ConfigError naming the key).
std::string ResolvedSyntheticYaml(const JobSpec& job, const SessionSpec& session);
// Renders session.path if needed; returns true when it rendered. Throws ConfigError / InputError.
bool EnsureSyntheticFolder(const JobSpec& job, const SessionSpec& session);

}  // namespace recon
