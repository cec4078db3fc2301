#include "pipeline/sources/synthetic_session.h"

#include "pipeline/config/options.h"
#include "pipeline/io/file_util.h"
#include "pipeline/sources/synthetic_options.h"

namespace recon {

std::vector<OptionRow> SyntheticOptionRows() { return ListOptions("", SyntheticOptions{}); }

SyntheticOptions SyntheticOptionsFromSession(const JobSpec& job, const SessionSpec& s) {
  SyntheticOptions o;
  ReadOptions(s.synthetic, "sessions." + s.name + ".synthetic", job.file, &o);
  CheckUnder(
      "sessions." + s.name + ".synthetic.", [&] { o.Check(); }, job.file, s.line);
  return o;
}

std::string ResolvedSyntheticYaml(const JobSpec& job, const SessionSpec& s) {
  return OptionsToYaml(SyntheticOptionsFromSession(job, s));
}

bool EnsureSyntheticFolder(const JobSpec& job, const SessionSpec& s) {
  const SyntheticOptions o = SyntheticOptionsFromSession(job, s);
  const std::string marker = JoinPath(s.path, "synthetic_options.txt");
  if (FileExists(marker) && ReadFileToString(marker) == SyntheticOptionsText(o)) return false;
  MakeDirs(ParentDir(s.path));
  WriteSyntheticTumFolder(o, s.path);
  return true;
}

}  // namespace recon
