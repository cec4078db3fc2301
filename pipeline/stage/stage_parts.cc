// Item ranges of a stage (stage.h): running a range into a part file, and merging the parts.
#include <omp.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/stage/stage.h"

namespace recon {
namespace {

constexpr const char* kPartSchema = "rgbd-recon part/1";

// %.17g: every double reads back to the same bits.
std::string Exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

void EmitStringMap(YAML::Emitter* e, const std::map<std::string, std::string>& m) {
  *e << YAML::BeginMap;
  for (const auto& [k, v] : m) *e << YAML::Key << k << YAML::Value << YAML::DoubleQuoted << v;
  *e << YAML::EndMap;
}
void EmitDoubleMap(YAML::Emitter* e, const std::map<std::string, double>& m) {
  *e << YAML::BeginMap;
  for (const auto& [k, v] : m) *e << YAML::Key << k << YAML::Value << Exact(v);
  *e << YAML::EndMap;
}
std::map<std::string, std::string> StringMap(const YAML::Node& n) {
  std::map<std::string, std::string> m;
  for (const auto& kv : n) m[kv.first.as<std::string>()] = kv.second.as<std::string>();
  return m;
}
std::map<std::string, double> DoubleMap(const YAML::Node& n) {
  std::map<std::string, double> m;
  for (const auto& kv : n) m[kv.first.as<std::string>()] = std::strtod(kv.second.as<std::string>().c_str(), nullptr);
  return m;
}

std::string PartText(const StageDef& def, const StagePlan& plan, const ItemBatch& b) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "schema" << YAML::Value << kPartSchema;
  e << YAML::Key << "stage" << YAML::Value << def.name();
  e << YAML::Key << "producer" << YAML::Value << def.producer;
  e << YAML::Key << "config_hash" << YAML::Value << plan.config_hash;
  e << YAML::Key << "inputs" << YAML::Value;
  EmitStringMap(&e, plan.inputs);
  e << YAML::Key << "total" << YAML::Value << b.total;
  e << YAML::Key << "first" << YAML::Value << b.range.first;
  e << YAML::Key << "last" << YAML::Value << b.range.last;
  e << YAML::Key << "timings_s" << YAML::Value;
  EmitDoubleMap(&e, b.timings_s);
  e << YAML::Key << "records" << YAML::Value << YAML::BeginSeq;
  for (const ItemRecord& r : b.records) {
    e << YAML::BeginMap << YAML::Key << "item" << YAML::Value << r.item;
    e << YAML::Key << "outputs" << YAML::Value;
    EmitStringMap(&e, r.outputs);
    e << YAML::Key << "rows" << YAML::Value;
    EmitStringMap(&e, r.rows);
    e << YAML::Key << "values" << YAML::Value;
    EmitDoubleMap(&e, r.values);
    if (!r.failure.reason.empty()) {
      e << YAML::Key << "failure" << YAML::Value << YAML::BeginMap;
      e << YAML::Key << "item" << YAML::Value << r.failure.item;
      e << YAML::Key << "reason" << YAML::Value << r.failure.reason;
      e << YAML::Key << "detail" << YAML::Value << YAML::DoubleQuoted << r.failure.detail;
      e << YAML::EndMap;
    }
    e << YAML::EndMap;
  }
  e << YAML::EndSeq << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

// One part file, checked against this job's plan (InputError naming the file otherwise).
ItemBatch ReadPart(const std::string& path, const StageDef& def, const StagePlan& plan) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError(path, std::string("not a readable part: ") + e.what());
  }
  try {
    if (n["schema"].as<std::string>() != kPartSchema || n["stage"].as<std::string>() != def.name())
      throw InputError(path, "not a part of stage " + def.name());
    if (n["producer"].as<std::string>() != def.producer)
      throw InputError(path,
                       "made by " + n["producer"].as<std::string>() + ", not " + def.producer + ": rerun its items");
    if (n["config_hash"].as<std::string>() != plan.config_hash)
      throw InputError(path, "made with other options (config hash " + n["config_hash"].as<std::string>() +
                                 ", this job's " + plan.config_hash + "): rerun its items");
    if (StringMap(n["inputs"]) != plan.inputs)
      throw InputError(path, "made from other inputs (an upstream stage changed since): rerun its items");
    ItemBatch b;
    b.total = n["total"].as<int64_t>();
    b.range.first = n["first"].as<int64_t>();
    b.range.last = n["last"].as<int64_t>();
    b.timings_s = DoubleMap(n["timings_s"]);
    for (const YAML::Node& r : n["records"]) {
      ItemRecord rec;
      rec.item = r["item"].as<int64_t>();
      rec.outputs = StringMap(r["outputs"]);
      rec.rows = StringMap(r["rows"]);
      rec.values = DoubleMap(r["values"]);
      if (r["failure"]) {
        rec.failure.item = r["failure"]["item"].as<int64_t>();
        rec.failure.reason = r["failure"]["reason"].as<std::string>();
        rec.failure.detail = r["failure"]["detail"].as<std::string>();
      }
      b.records.push_back(std::move(rec));
    }
    if (static_cast<int64_t>(b.records.size()) != b.range.last - b.range.first + 1)
      throw InputError(path, "has " + std::to_string(b.records.size()) + " records for items " +
                                 std::to_string(b.range.first) + ".." + std::to_string(b.range.last));
    for (size_t i = 0; i < b.records.size(); ++i)
      if (b.records[i].item != b.range.first + static_cast<int64_t>(i))
        throw InputError(path, "records out of order at item " + std::to_string(b.records[i].item));
    return b;
  } catch (const YAML::Exception& e) {
    throw InputError(path, std::string("not a complete part: ") + e.what());
  }
}

std::string PartName(ItemRange r) { return std::to_string(r.first) + "-" + std::to_string(r.last) + ".yaml"; }

}  // namespace

ItemRange ParseItemRange(const std::string& text, const char* flag) {
  const size_t colon = text.find(':');
  ItemRange r;
  char* end = nullptr;
  bool ok = colon != std::string::npos && colon > 0 && colon + 1 < text.size();
  if (ok) {
    r.first = std::strtoll(text.c_str(), &end, 10);
    ok = end == text.c_str() + colon;
  }
  if (ok) {
    r.last = std::strtoll(text.c_str() + colon + 1, &end, 10);
    ok = *end == '\0';
  }
  if (!ok || r.first < 0 || r.last < r.first)
    throw ConfigError("'" + text + "' is not an item range FIRST:LAST (0-based, inclusive, FIRST <= LAST)", flag);
  return r;
}

ItemRange ChunkRange(int64_t chunk, int64_t per_chunk) { return {chunk * per_chunk, (chunk + 1) * per_chunk - 1}; }

std::string PartsDir(const StageContext& ctx) { return JoinPath(ctx.stage_dir, "parts"); }

void RemoveParts(const StageContext& ctx) {
  std::error_code ec;
  std::filesystem::remove_all(PartsDir(ctx), ec);
  if (ec) throw OutputError(PartsDir(ctx), "cannot remove the parts of an earlier split: " + ec.message());
}

std::string RunStageItems(const StageDef& def, const StageContext& ctx, StageReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!def.SupportsItems()) throw ConfigError("stage " + def.name() + " does not run item ranges", "--items");
  omp_set_num_threads(ctx.threads);
  const StagePlan plan = PlanStage(def, ctx);
  MakeDirs(ctx.stage_dir);
  // The items written below are not what the old manifest lists.
  std::remove(JoinPath(ctx.stage_dir, kManifestName).c_str());
  const ItemBatch b = def.compute_items(ctx, plan);
  report->stage = def.name();
  report->session = ctx.session->name;
  report->wall_s = SecondsSince(t0);
  if (b.records.empty()) {
    report->summary = "no items in " + std::to_string(ctx.items.first) + ":" + std::to_string(ctx.items.last) +
                      " (the stage has " + std::to_string(b.total) + ")";
    return "";
  }
  const std::string path = JoinPath(PartsDir(ctx), PartName(b.range));
  MakeDirs(PartsDir(ctx));
  WriteFileAtomic(path, PartText(def, plan, b));
  int64_t failed = 0;
  for (const ItemRecord& r : b.records) failed += !r.failure.reason.empty();
  report->summary = "items " + std::to_string(b.range.first) + ".." + std::to_string(b.range.last) + " of " +
                    std::to_string(b.total) + " (" + std::to_string(failed) + " failed) -> " + path;
  return path;
}

StageReport MergeStageParts(const StageDef& def, const StageContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!def.SupportsItems()) throw ConfigError("stage " + def.name() + " has no item parts to merge", "--merge");
  const StagePlan plan = PlanStage(def, ctx);
  const std::string dir = PartsDir(ctx);
  std::vector<std::string> paths;
  std::error_code ec;
  for (const auto& f : std::filesystem::directory_iterator(dir, ec))
    if (f.path().extension() == ".yaml") paths.push_back(f.path().string());
  if (paths.empty()) throw InputError(dir, "no parts to merge: run recon-" + def.name() + " --items FIRST:LAST first");
  std::vector<std::pair<ItemBatch, std::string>> parts;
  for (const std::string& p : paths) parts.emplace_back(ReadPart(p, def, plan), p);
  std::sort(parts.begin(), parts.end(),
            [](const auto& a, const auto& b) { return a.first.range.first < b.first.range.first; });
  ItemBatch all;
  all.total = parts.front().first.total;
  all.range = {0, all.total - 1};
  int64_t next = 0;
  for (auto& [b, path] : parts) {
    if (b.total != all.total)
      throw InputError(path, "counts " + std::to_string(b.total) + " items, another part " + std::to_string(all.total));
    if (b.range.first < next)
      throw InputError(path, "overlaps the part before it (items " + std::to_string(b.range.first) + ".." +
                                 std::to_string(next - 1) + " twice): remove one of them");
    if (b.range.first > next)
      throw InputError(JoinPath(dir, PartName({next, b.range.first - 1})),
                       "missing: no part has items " + std::to_string(next) + ".." + std::to_string(b.range.first - 1) +
                           ": run recon-" + def.name() + " --items " + std::to_string(next) + ":" +
                           std::to_string(b.range.first - 1));
    next = b.range.last + 1;
    for (ItemRecord& r : b.records) all.records.push_back(std::move(r));
    for (const auto& [k, v] : b.timings_s) all.timings_s[k] += v;
  }
  if (next < all.total)
    throw InputError(JoinPath(dir, PartName({next, all.total - 1})),
                     "missing: no part has items " + std::to_string(next) + ".." + std::to_string(all.total - 1) +
                         ": run recon-" + def.name() + " --items " + std::to_string(next) + ":" +
                         std::to_string(all.total - 1));
  StageReport r = def.finish_items(ctx, plan, all);
  FinishStageReport(def, ctx, plan, t0, &r);
  if (r.status != StageStatus::kFailed) RemoveParts(ctx);
  return r;
}

}  // namespace recon
