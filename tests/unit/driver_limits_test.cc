// The documented limits are the enforced ones: config/defaults.yaml (`recon defaults`, the job
// reference) prints each key's range (OptionRow::limits, from its field table); every numeric key
// of job: and stages: is set, through --set, to each finite end of the range as documented, which
// the job loader must accept for that key, and just past it, which it must refuse naming that key. A hand-written
// Check() narrower than the table (e.g. "> 0.0005" where the table says [0.0005, 1]) fails here.
// A cross-field rule may still refuse an end: one naming another key (truncation_m at voxel_size_m =
// 1), or the key itself against another one of its section (max_iterations >= min_iterations).
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <tuple>

#include "pipeline/config/job.h"
#include "pipeline/driver/job_runner.h"
#include "pipeline/driver/stage_list.h"
#include "tests/support/test_support.h"

namespace recon {
namespace {

struct Key {
  std::string path;  // e.g. "stages.fuse_map.voxel.voxel_size_m"
  OptionRow row;
  double min = -INFINITY, max = INFINITY;  // as documented
  bool min_open = false;
};

// The range of the documented text (Limits::Describe: "in [a, b]", "in (a, b]", ">= a", "> a", "<= b").
void ParseDocumented(Key* k) {
  const std::string& t = k->row.limits;
  double a = 0, b = 0;
  if (std::sscanf(t.c_str(), "in [%lf, %lf]", &a, &b) == 2) {
    k->min = a, k->max = b;
  } else if (std::sscanf(t.c_str(), "in (%lf, %lf]", &a, &b) == 2) {
    k->min = a, k->max = b, k->min_open = true;
  } else if (std::sscanf(t.c_str(), ">= %lf", &a) == 1) {
    k->min = a;
  } else if (std::sscanf(t.c_str(), "> %lf", &a) == 1) {
    k->min = a, k->min_open = true;
  } else if (std::sscanf(t.c_str(), "<= %lf", &b) == 1) {
    k->max = b;
  }
}

std::vector<Key> NumericKeys() {
  std::vector<Key> keys;
  auto add = [&](const std::string& prefix, const std::vector<OptionRow>& rows) {
    for (const OptionRow& r : rows)
      if (!r.is_section && (r.type == "integer" || r.type == "number")) {
        keys.push_back({prefix + r.key, r});
        ParseDocumented(&keys.back());
      }
  };
  add("job.", ListOptions("", JobOptions{}));
  for (const StageDef* def : AllStageDefs()) add("stages." + def->name() + ".", def->list_options());
  return keys;
}

// The ConfigError that loading the job with key=value raises, if any.
std::optional<ConfigError> LoadWith(const std::string& job, const std::string& key, double value, bool integer) {
  const std::string text = integer ? fmt::format("{}", static_cast<long long>(value)) : fmt::format("{}", value);
  try {
    LoadCheckedJob(job, {key + "=" + text});
  } catch (const ConfigError& e) {
    return e;
  }
  return std::nullopt;
}

// A cross-field rule ("must be >= min_iterations (10)") names the other key of the same section.
bool NamesAnotherKey(const std::string& message, const Key& k, const std::vector<Key>& keys) {
  const std::string parent = k.path.substr(0, k.path.rfind('.') + 1);
  for (const Key& o : keys)
    if (&o != &k && o.path.rfind(parent, 0) == 0 && message.find(o.path.substr(parent.size())) != std::string::npos)
      return true;
  return false;
}

TEST(Limits, EveryDocumentedRangeIsTheEnforcedOne) {
  testing::TempDir dir;
  const std::string job = testing::WriteSyntheticJob(dir, "{preset: middle, trajectory: trail, num_frames: 4}");
  const std::vector<Key> keys = NumericKeys();
  ASSERT_GT(keys.size(), 100u);  // the table is walked (job and every stage)
  int ends = 0;
  for (const Key& k : keys) {
    const bool integer = k.row.type == "integer";
    auto past = [&](double end, double dir) {
      return integer ? end + dir : end + dir * std::max(1e-9, std::abs(end) * 1e-6);
    };
    for (const auto& [end, closed, dir] : {std::tuple{k.min, !k.min_open, -1.0}, std::tuple{k.max, true, 1.0}}) {
      if (!std::isfinite(end) || std::abs(end) > 1e15) continue;
      ++ends;
      if (closed) {
        const auto err = LoadWith(job, k.path, end, integer);
        EXPECT_FALSE(err && err->key() == k.path && !NamesAnotherKey(err->message(), k, keys))
            << k.path << " = " << end << " is documented as allowed (" << k.row.limits
            << ") but refused: " << err->what();
      }
      const double out = closed ? past(end, dir) : end;
      const auto err = LoadWith(job, k.path, out, integer);
      EXPECT_TRUE(err && err->key() == k.path)
          << k.path << " = " << out << " is outside the documented " << k.row.limits << " but "
          << (err ? std::string("the error names ") + err->key() : std::string("accepted"));
    }
  }
  EXPECT_GT(ends, 100);
}

}  // namespace
}  // namespace recon
