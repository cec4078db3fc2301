// Option binding: one field table per options struct serves every use of it.
//
// An options struct stays a plain struct with in-class defaults (DESIGN.md convention 2). Its
// fields are listed once, in a free function found by argument-dependent lookup:
//
//   template <class V> void Visit(V& v, ExtractFramesOptions& o) {
//     v("max_frames", o.max_frames, "frames", "stop after this many frames (0 = all)", Min(0));
//     v.Section("undistort", o.undistort, "undistortion of colour and depth");
//   }
//
// and the visitors below use that list to read YAML (unknown keys, wrong types and out-of-range
// values become ConfigError with key path, file, line and the closest known key), to write the
// resolved YAML, and to list every key with unit and meaning (config/defaults.yaml).
// Cross-field constraints stay in the struct's Check(). Not thread safe (one visitor per thread).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <initializer_list>
#include <type_traits>
#include <utility>
#include <vector>

#include "pipeline/core/error.h"

namespace recon {

// Allowed values of a field. Numbers: [min, max] (min exclusive when min_open). Strings: choices.
struct Limits {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  std::vector<std::string> choices;
  std::string Describe() const;
};
inline Limits Min(double v) {
  Limits l;
  l.min = v;
  return l;
}
inline Limits Positive() {
  Limits l;
  l.min = 0;
  l.min_open = true;
  return l;
}
inline Limits Range(double a, double b) {
  Limits l;
  l.min = a;
  l.max = b;
  return l;
}
inline Limits OneOf(std::vector<std::string> c) {
  Limits l;
  l.choices = std::move(c);
  return l;
}

// Named values of an enum field: v("method", o.method, "", "help", Choices<M>({{"brute", M::kBrute}, ...})).
template <class E> struct Choices {
  std::vector<std::pair<std::string, E>> items;
  Choices(std::initializer_list<std::pair<std::string, E>> l) : items(l) {}
  std::string NameOf(E e) const {
    for (const auto& [n, v] : items)
      if (v == e) return n;
    return "?";
  }
  Limits AsLimits() const {
    Limits l;
    for (const auto& it : items) l.choices.push_back(it.first);
    return l;
  }
};

// Levenshtein-closest of candidates to key ("" when none is close).
std::string ClosestKey(const std::string& key, const std::vector<std::string>& candidates);
int YamlLine(const YAML::Node& n);  // 1-based line of a node, 0 when unknown
std::string KeyPath(const std::string& prefix, const std::string& key);

template <class T> struct FieldTraits;
template <> struct FieldTraits<bool> {
  static const char* Name() { return "boolean"; }
};
template <> struct FieldTraits<int> {
  static const char* Name() { return "integer"; }
};
template <> struct FieldTraits<int64_t> {
  static const char* Name() { return "integer"; }
};
template <> struct FieldTraits<uint32_t> {
  static const char* Name() { return "integer"; }
};
template <> struct FieldTraits<uint64_t> {
  static const char* Name() { return "integer"; }
};
template <> struct FieldTraits<float> {
  static const char* Name() { return "number"; }
};
template <> struct FieldTraits<double> {
  static const char* Name() { return "number"; }
};
template <> struct FieldTraits<std::string> {
  static const char* Name() { return "string"; }
};
template <> struct FieldTraits<std::vector<std::string>> {
  static const char* Name() { return "list of strings"; }
};
template <> struct FieldTraits<std::vector<double>> {
  static const char* Name() { return "list of numbers"; }
};

// ---- reading ----
class YamlOptionReader {
 public:
  // node: a map (or null/absent: all defaults). key_path: e.g. "stages.extract_frames".
  YamlOptionReader(const YAML::Node& node, std::string key_path, std::string file);

  template <class T>
  void operator()(const char* key, T& value, const char* unit, const char* help, const Limits& lim = {}) {
    known_.push_back(key);
    if (!node_.IsMap()) return;
    const YAML::Node n = node_[key];
    if (!n) return;
    value = Parse<T>(n, KeyPath(path_, key));
    CheckLimits(value, lim, n, KeyPath(path_, key));
  }
  template <class E>
  void operator()(const char* key, E& value, const char* unit, const char* help, const Choices<E>& choices) {
    known_.push_back(key);
    if (!node_.IsMap()) return;
    const YAML::Node n = node_[key];
    if (!n) return;
    const std::string name = Parse<std::string>(n, KeyPath(path_, key));
    for (const auto& [c, v] : choices.items)
      if (c == name) {
        value = v;
        return;
      }
    throw ConfigError("must be " + choices.AsLimits().Describe() + ", got '" + name + "'", KeyPath(path_, key), file_,
                      YamlLine(n));
  }
  template <class S> void Section(const char* key, S& sub, const char* help) {
    known_.push_back(key);
    YAML::Node n = node_.IsMap() ? node_[key] : YAML::Node();
    if (n && !n.IsMap() && !n.IsNull())
      throw ConfigError("expected a map of options", KeyPath(path_, key), file_, YamlLine(n));
    YamlOptionReader r(n ? n : YAML::Node(), KeyPath(path_, key), file_);
    Visit(r, sub);
    r.Finish();
  }
  // Throws ConfigError for the first key of the map that no field or section claimed.
  void Finish() const;
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }

  template <class T> T Parse(const YAML::Node& n, const std::string& key) const;

 private:
  template <class T>
  void CheckLimits(const T& v, const Limits& lim, const YAML::Node& n, const std::string& key) const {
    if constexpr (std::is_arithmetic<T>::value && !std::is_same<T, bool>::value) {
      const double d = static_cast<double>(v);
      if (d < lim.min || (lim.min_open && d <= lim.min) || d > lim.max) {
        std::ostringstream s;
        s << "must be " << lim.Describe() << ", got " << v;
        throw ConfigError(s.str(), key, file_, YamlLine(n));
      }
    } else if constexpr (std::is_same<T, std::string>::value) {
      if (!lim.choices.empty()) {
        for (const auto& c : lim.choices)
          if (c == v) return;
        throw ConfigError("must be " + lim.Describe() + ", got '" + v + "'", key, file_, YamlLine(n));
      }
    }
  }
  YAML::Node node_;
  std::string path_, file_;
  std::vector<std::string> known_;
};

// ---- writing the resolved configuration ----
class YamlOptionWriter {
 public:
  explicit YamlOptionWriter(YAML::Emitter* e) : e_(e) {}
  template <class T> void operator()(const char* key, T& value, const char*, const char*, const Limits& = {}) {
    *e_ << YAML::Key << key << YAML::Value;
    if constexpr (std::is_same<T, std::vector<std::string>>::value || std::is_same<T, std::vector<double>>::value) {
      *e_ << YAML::Flow << YAML::BeginSeq;
      for (const auto& x : value) Emit(x);
      *e_ << YAML::EndSeq;
    } else {
      Emit(value);
    }
  }
  template <class E> void operator()(const char* key, E& value, const char*, const char*, const Choices<E>& choices) {
    *e_ << YAML::Key << key << YAML::Value << choices.NameOf(value);
  }
  template <class S> void Section(const char* key, S& sub, const char*) {
    *e_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    Visit(*this, sub);
    *e_ << YAML::EndMap;
  }

 private:
  template <class T> void Emit(const T& v) {
    if constexpr (std::is_floating_point<T>::value) {
      *e_ << FormatNumber(static_cast<double>(v), std::is_same<T, float>::value);
    } else if constexpr (std::is_same<T, bool>::value) {
      *e_ << (v ? "true" : "false");
    } else {
      *e_ << v;
    }
  }
  // Shortest decimal text that reads back to v (as a float when single: 1.2, not 1.2000000476837158).
  static std::string FormatNumber(double v, bool single = false);
  YAML::Emitter* e_;
};

// ---- listing every key (defaults.yaml, `recon defaults`) ----
struct OptionRow {
  std::string key;           // full key path
  std::string type;          // "integer", "number", ...
  std::string default_text;  // the default as YAML text
  std::string unit, help, limits;
  bool is_section = false;
};
class OptionLister {
 public:
  explicit OptionLister(std::string prefix) : prefix_(std::move(prefix)) {}
  template <class T>
  void operator()(const char* key, T& value, const char* unit, const char* help, const Limits& lim = {}) {
    YAML::Emitter e;
    e << YAML::BeginMap;
    YamlOptionWriter w(&e);
    w(key, value, unit, help, lim);
    e << YAML::EndMap;
    std::string text = e.c_str();
    text = text.substr(text.find(':') + 1);
    while (!text.empty() && text[0] == ' ') text.erase(0, 1);
    rows_.push_back({KeyPath(prefix_, key), FieldTraits<T>::Name(), text, unit, help,
                     lim.choices.empty() && std::isinf(lim.min) && std::isinf(lim.max) ? "" : lim.Describe(), false});
  }
  template <class E>
  void operator()(const char* key, E& value, const char* unit, const char* help, const Choices<E>& choices) {
    rows_.push_back(
        {KeyPath(prefix_, key), "string", choices.NameOf(value), unit, help, choices.AsLimits().Describe(), false});
  }
  template <class S> void Section(const char* key, S& sub, const char* help) {
    rows_.push_back({KeyPath(prefix_, key), "section", "", "", help, "", true});
    OptionLister l(KeyPath(prefix_, key));
    Visit(l, sub);
    rows_.insert(rows_.end(), l.rows_.begin(), l.rows_.end());
  }
  const std::vector<OptionRow>& rows() const { return rows_; }

 private:
  std::string prefix_;
  std::vector<OptionRow> rows_;
};

// Runs check() (an options struct's Check(), whose ConfigError keys are relative to the struct) and
// rethrows its error with the key under prefix, e.g. "stages.align_pairs.fit." + "max_mse_m2".
// file / line name where the options came from when the error itself does not say.
template <class F> void CheckUnder(const std::string& prefix, F&& check, const std::string& file = "", int line = 0) {
  try {
    check();
  } catch (const ConfigError& e) {
    throw ConfigError(e.message(), prefix + e.key(), e.file().empty() ? file : e.file(),
                      e.file().empty() ? line : e.line());
  }
}

// Helpers for a whole options struct.
template <class S>
void ReadOptions(const YAML::Node& node, const std::string& key_path, const std::string& file, S* out) {
  if (node && !node.IsMap() && !node.IsNull())
    throw ConfigError("expected a map of options", key_path, file, YamlLine(node));
  YamlOptionReader r(node, key_path, file);
  Visit(r, *out);
  r.Finish();
}
template <class S> void EmitOptions(YAML::Emitter* e, S& s) {
  *e << YAML::BeginMap;
  YamlOptionWriter w(e);
  Visit(w, s);
  *e << YAML::EndMap;
}
template <class S> std::string OptionsToYaml(S s) {
  YAML::Emitter e;
  EmitOptions(&e, s);
  return e.c_str();
}
template <class S> std::vector<OptionRow> ListOptions(const std::string& prefix, S s) {
  OptionLister l(prefix);
  Visit(l, s);
  return l.rows();
}

// Forwards every field and section to V except the top-level section named `skip`.
template <class V> struct SkipSectionVisitor {
  V* v;
  const char* skip;
  template <class T, class L> void operator()(const char* k, T& x, const char* u, const char* h, const L& l) {
    (*v)(k, x, u, h, l);
  }
  template <class T> void operator()(const char* k, T& x, const char* u, const char* h) { (*v)(k, x, u, h); }
  template <class S> void Section(const char* k, S& sub, const char* h) {
    if (std::string(k) != skip) v->Section(k, sub, h);
  }
};
// OptionsToYaml without the top-level section `skip`: a stage hashes a section only for the
// sessions that use it (e.g. stages.align_pairs.laser), so adding one leaves the others' hashes.
template <class S> std::string OptionsToYamlWithout(S s, const char* skip) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  YamlOptionWriter w(&e);
  SkipSectionVisitor<YamlOptionWriter> sv{&w, skip};
  Visit(sv, s);
  e << YAML::EndMap;
  return e.c_str();
}

}  // namespace recon
