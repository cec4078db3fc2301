// The option binder: one field table reads, writes and lists an options struct.
#include <gtest/gtest.h>

#include "pipeline/config/options.h"

namespace recon {
namespace {

struct Inner {
  double radius_m = 0.02;
};
template <class V> void Visit(V& v, Inner& o) { v("radius_m", o.radius_m, "m", "neighbourhood radius", Positive()); }
struct Outer {
  int count = 3;
  bool flag = false;
  std::string mode = "fast";
  std::vector<std::string> order = {"a", "b"};
  Inner inner;
};
template <class V> void Visit(V& v, Outer& o) {
  v("count", o.count, "items", "how many", Range(1, 10));
  v("flag", o.flag, "", "a switch");
  v("mode", o.mode, "", "speed", OneOf({"fast", "slow"}));
  v("order", o.order, "", "filter order");
  v.Section("inner", o.inner, "nested options");
}

Outer Read(const std::string& yaml) {
  Outer o;
  ReadOptions(YAML::Load(yaml), "stages.s", "job.yaml", &o);
  return o;
}

std::string ErrorOf(const std::string& yaml) {
  try {
    Read(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Options, ReadsKeepsDefaultsAndNests) {
  const Outer o = Read("count: 5\ninner: {radius_m: 0.5}\norder: [x]\n");
  EXPECT_EQ(o.count, 5);
  EXPECT_FALSE(o.flag);
  EXPECT_EQ(o.mode, "fast");
  EXPECT_EQ(o.order, std::vector<std::string>{"x"});
  EXPECT_DOUBLE_EQ(o.inner.radius_m, 0.5);
  const Outer d = Read("");
  EXPECT_EQ(d.count, 3);
}

TEST(Options, ErrorsNameKeyFileLine) {
  EXPECT_EQ(ErrorOf("count: 11\n"), "job.yaml:1: key 'stages.s.count': must be in [1, 10], got 11");
  EXPECT_EQ(ErrorOf("flag: 1\nmode: medium\n"), "job.yaml:1: key 'stages.s.flag': expected true or false, got '1'");
  EXPECT_EQ(ErrorOf("mode: medium\n"), "job.yaml:1: key 'stages.s.mode': must be one of fast|slow, got 'medium'");
  EXPECT_EQ(ErrorOf("inner:\n  radius: 1\n"),
            "job.yaml:2: key 'stages.s.inner.radius': unknown key; did you mean 'radius_m'?");
  EXPECT_EQ(ErrorOf("inner: {radius_m: 0}\n"), "job.yaml:1: key 'stages.s.inner.radius_m': must be > 0, got 0");
  EXPECT_EQ(ErrorOf("inner: 3\n"), "job.yaml:1: key 'stages.s.inner': expected a map of options");
  EXPECT_EQ(ErrorOf("count: 2.5\n"), "job.yaml:1: key 'stages.s.count': expected an integer, got '2.5'");
  EXPECT_EQ(ErrorOf("zzzzzz: 1\n"), "job.yaml:1: key 'stages.s.zzzzzz': unknown key");
}

TEST(Options, WriterRoundTripsThroughReader) {
  Outer o;
  o.count = 7;
  o.inner.radius_m = 0.125;
  o.order = {"c"};
  const std::string text = OptionsToYaml(o);
  const Outer back = Read(text);
  EXPECT_EQ(back.count, 7);
  EXPECT_DOUBLE_EQ(back.inner.radius_m, 0.125);
  EXPECT_EQ(back.order, std::vector<std::string>{"c"});
  EXPECT_NE(text.find("radius_m: 0.125"), std::string::npos) << text;
}

TEST(Options, ListerGivesEveryKeyWithUnitAndHelp) {
  const auto rows = ListOptions("", Outer{});
  std::vector<std::string> keys;
  for (const auto& r : rows) keys.push_back(r.key);
  EXPECT_EQ(keys, (std::vector<std::string>{"count", "flag", "mode", "order", "inner", "inner.radius_m"}));
  EXPECT_EQ(rows[0].unit, "items");
  EXPECT_EQ(rows[0].default_text, "3");
  EXPECT_EQ(rows[5].limits, "> 0");
  EXPECT_TRUE(rows[4].is_section);
}

TEST(Options, ClosestKey) {
  EXPECT_EQ(ClosestKey("strid", {"stride", "first"}), "stride");
  EXPECT_EQ(ClosestKey("qqqqqqqq", {"stride", "first"}), "");
}

}  // namespace
}  // namespace recon

namespace recon {
namespace {
enum class Speed { kFast, kSlow };
struct WithEnum {
  Speed speed = Speed::kFast;
};
template <class V> void Visit(V& v, WithEnum& o) {
  v("speed", o.speed, "", "how fast", Choices<Speed>({{"fast", Speed::kFast}, {"slow", Speed::kSlow}}));
}
TEST(Options, EnumFieldsReadWriteAndList) {
  WithEnum o;
  ReadOptions(YAML::Load("speed: slow"), "s", "f.yaml", &o);
  EXPECT_EQ(o.speed, Speed::kSlow);
  EXPECT_NE(OptionsToYaml(o).find("speed: slow"), std::string::npos);
  const auto rows = ListOptions("", WithEnum{});
  EXPECT_EQ(rows[0].default_text, "fast");
  EXPECT_EQ(rows[0].limits, "one of fast|slow");
  try {
    ReadOptions(YAML::Load("speed: medium"), "s", "f.yaml", &o);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "f.yaml:1: key 's.speed': must be one of fast|slow, got 'medium'");
  }
}
}  // namespace
}  // namespace recon
