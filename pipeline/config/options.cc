#include "pipeline/config/options.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>

namespace recon {

std::string Limits::Describe() const {
  if (!choices.empty()) {
    std::string s = "one of ";
    for (size_t i = 0; i < choices.size(); ++i) s += (i ? "|" : "") + choices[i];
    return s;
  }
  // Shortest round-trip digits: the documented end is the enforced one (0.999999999 is not "1").
  if (!std::isinf(min) && !std::isinf(max)) return fmt::format("in {}{}, {}]", min_open ? "(" : "[", min, max);
  if (!std::isinf(min)) return fmt::format("{} {}", min_open ? ">" : ">=", min);
  if (!std::isinf(max)) return fmt::format("<= {}", max);
  return "finite";
}

std::string ClosestKey(const std::string& key, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::string::npos;
  for (const auto& c : candidates) {
    std::vector<size_t> prev(c.size() + 1), cur(c.size() + 1);
    for (size_t j = 0; j <= c.size(); ++j) prev[j] = j;
    for (size_t i = 1; i <= key.size(); ++i) {
      cur[0] = i;
      for (size_t j = 1; j <= c.size(); ++j)
        cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (key[i - 1] == c[j - 1] ? 0 : 1)});
      std::swap(prev, cur);
    }
    if (prev[c.size()] < best_d) {
      best_d = prev[c.size()];
      best = c;
    }
  }
  // Close means at most a third of the key edited (and at least one edit allowed).
  if (best_d == std::string::npos || best_d > std::max<size_t>(2, key.size() / 3)) return "";
  return best;
}

int YamlLine(const YAML::Node& n) {
  if (!n) return 0;
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

std::string KeyPath(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

YamlOptionReader::YamlOptionReader(const YAML::Node& node, std::string key_path, std::string file)
    : node_(node ? node : YAML::Node()), path_(std::move(key_path)), file_(std::move(file)) {}
// (An absent key's node is "invalid" in yaml-cpp and throws on any query: keep a null node instead.)

void YamlOptionReader::Finish() const {
  if (!node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string k = kv.first.as<std::string>();
    if (std::find(known_.begin(), known_.end(), k) != known_.end()) continue;
    const std::string close = ClosestKey(k, known_);
    throw ConfigError("unknown key" + (close.empty() ? std::string() : "; did you mean '" + close + "'?"),
                      KeyPath(path_, k), file_, YamlLine(kv.first));
  }
}

namespace {
[[noreturn]] void TypeError(const YAML::Node& n, const std::string& key, const std::string& file, const char* want) {
  std::string got = n.IsScalar() ? "'" + n.Scalar() + "'" : n.IsSequence() ? "a list" : n.IsMap() ? "a map" : "nothing";
  throw ConfigError(std::string("expected ") + want + ", got " + got, key, file, YamlLine(n));
}
template <class T> T ParseInteger(const YAML::Node& n, const std::string& key, const std::string& file) {
  if (!n.IsScalar()) TypeError(n, key, file, FieldTraits<T>::Name());
  const std::string& s = n.Scalar();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno == ERANGE) TypeError(n, key, file, "an integer");
  if (std::is_unsigned<T>::value && v < 0) throw ConfigError("must be >= 0, got " + s, key, file, YamlLine(n));
  if (v < static_cast<long long>(std::numeric_limits<T>::lowest()) ||
      (v > 0 && static_cast<unsigned long long>(v) > static_cast<unsigned long long>(std::numeric_limits<T>::max())))
    throw ConfigError("out of range for an integer field, got " + s, key, file, YamlLine(n));
  return static_cast<T>(v);
}
double ParseNumber(const YAML::Node& n, const std::string& key, const std::string& file) {
  if (!n.IsScalar()) TypeError(n, key, file, "a number");
  const std::string& s = n.Scalar();
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v)) TypeError(n, key, file, "a finite number");
  return v;
}
}  // namespace

template <> bool YamlOptionReader::Parse<bool>(const YAML::Node& n, const std::string& key) const {
  if (n.IsScalar()) {
    const std::string& s = n.Scalar();
    if (s == "true" || s == "True" || s == "yes" || s == "on") return true;
    if (s == "false" || s == "False" || s == "no" || s == "off") return false;
  }
  TypeError(n, key, file_, "true or false");
}
template <> int YamlOptionReader::Parse<int>(const YAML::Node& n, const std::string& key) const {
  return ParseInteger<int>(n, key, file_);
}
template <> int64_t YamlOptionReader::Parse<int64_t>(const YAML::Node& n, const std::string& key) const {
  return ParseInteger<int64_t>(n, key, file_);
}
template <> uint32_t YamlOptionReader::Parse<uint32_t>(const YAML::Node& n, const std::string& key) const {
  return ParseInteger<uint32_t>(n, key, file_);
}
template <> uint64_t YamlOptionReader::Parse<uint64_t>(const YAML::Node& n, const std::string& key) const {
  return ParseInteger<uint64_t>(n, key, file_);
}
template <> double YamlOptionReader::Parse<double>(const YAML::Node& n, const std::string& key) const {
  return ParseNumber(n, key, file_);
}
template <> float YamlOptionReader::Parse<float>(const YAML::Node& n, const std::string& key) const {
  return static_cast<float>(ParseNumber(n, key, file_));
}
template <> std::string YamlOptionReader::Parse<std::string>(const YAML::Node& n, const std::string& key) const {
  if (!n.IsScalar()) TypeError(n, key, file_, "a string");
  return n.Scalar();
}
template <>
std::vector<std::string> YamlOptionReader::Parse<std::vector<std::string>>(const YAML::Node& n,
                                                                           const std::string& key) const {
  if (!n.IsSequence()) TypeError(n, key, file_, "a list of strings");
  std::vector<std::string> out;
  for (const auto& x : n) out.push_back(Parse<std::string>(x, key));
  return out;
}
template <>
std::vector<double> YamlOptionReader::Parse<std::vector<double>>(const YAML::Node& n, const std::string& key) const {
  if (!n.IsSequence()) TypeError(n, key, file_, "a list of numbers");
  std::vector<double> out;
  for (const auto& x : n) out.push_back(ParseNumber(x, key, file_));
  return out;
}

std::string YamlOptionWriter::FormatNumber(double v, bool single) {
  auto same = [&](const std::string& t) {
    return single ? std::strtof(t.c_str(), nullptr) == static_cast<float>(v) : std::strtod(t.c_str(), nullptr) == v;
  };
  // Shortest text that reads back to the same double; plain decimals (no exponent) in the range
  // people write by hand, so resolved jobs read like the job files.
  const double a = std::abs(v);
  if (v == 0 || (a >= 1e-6 && a < 1e15)) {
    for (int p = 1; p <= 20; ++p) {
      const std::string t = fmt::format("{:.{}f}", v, p);
      if (same(t)) return t;
    }
  }
  for (int p = 1; p <= 17; ++p) {
    const std::string t = fmt::format("{:.{}g}", v, p);
    if (same(t)) return t;
  }
  return fmt::format("{:.17g}", v);
}

}  // namespace recon
