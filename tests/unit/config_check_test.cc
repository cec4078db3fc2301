// The option check helper: Require's message and key, CheckLimits against a field table (numbers,
// string choices, nested sections with their key prefix), and the same wording as the YAML reader.
#include <gtest/gtest.h>

#include <string>

#include "pipeline/config/check.h"

namespace recon {
namespace {

struct Inner {
  int count = 3;
};
struct Outer {
  double threshold_m = 0.5;
  double fraction = 0.2;
  std::string mode = "fast";
  Inner inner;
};
template <class V> void Visit(V& v, Inner& o) { v("count", o.count, "", "items", Min(1)); }
template <class V> void Visit(V& v, Outer& o) {
  v("threshold_m", o.threshold_m, "m", "gate", Positive());
  v("fraction", o.fraction, "", "share", Range(0, 1));
  v("mode", o.mode, "", "speed", OneOf({"fast", "slow"}));
  v.Section("inner", o.inner, "nested");
}

// "key: message" of the ConfigError f throws, "" when none.
template <class F> std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.key() + ": " + e.message();
  }
  return "";
}

TEST(ConfigCheck, RequireNamesKeyRequirementAndValue) {
  EXPECT_EQ(ErrorOf([] { Require(true, "k", "> 0", -1.0); }), "");
  EXPECT_EQ(ErrorOf([] { Require(false, "threshold_deg", "in (0, 180)", 200.5); }),
            "threshold_deg: must be in (0, 180), got 200.5");
  EXPECT_EQ(ErrorOf([] { Require(false, "num_frames", "in [1, 100000]", 0); }),
            "num_frames: must be in [1, 100000], got 0");
}

TEST(ConfigCheck, CheckLimitsAppliesTheFieldTable) {
  Outer o;
  EXPECT_EQ(ErrorOf([&] { CheckLimits(o); }), "");
  o.threshold_m = 0;  // Positive(): 0 is out
  EXPECT_EQ(ErrorOf([&] { CheckLimits(o); }), "threshold_m: must be > 0, got 0");
  o = Outer{}, o.fraction = 1.5;
  EXPECT_EQ(ErrorOf([&] { CheckLimits(o); }), "fraction: must be in [0, 1], got 1.5");
  o = Outer{}, o.fraction = std::nan("");
  EXPECT_NE(ErrorOf([&] { CheckLimits(o); }), "");
  o = Outer{}, o.mode = "medium";
  EXPECT_EQ(ErrorOf([&] { CheckLimits(o); }), "mode: must be one of fast|slow, got 'medium'");
  o = Outer{}, o.inner.count = 0;
  EXPECT_EQ(ErrorOf([&] { CheckLimits(o); }), "inner.count: must be >= 1, got 0");
  // Under a parent section, as a stage's Check() reports it.
  EXPECT_EQ(ErrorOf([&] { CheckUnder("stages.s.", [&] { CheckLimits(o); }); }),
            "stages.s.inner.count: must be >= 1, got 0");
}

TEST(ConfigCheck, SameWordingAsTheYamlReader) {
  Outer o;
  const std::string from_yaml =
      ErrorOf([&] { ReadOptions(YAML::Load("inner: {count: 0}"), "stages.s", "job.yaml", &o); });
  EXPECT_EQ(from_yaml, "stages.s.inner.count: must be >= 1, got 0");
}

}  // namespace
}  // namespace recon
