#include "pipeline/stage/stage_table.h"

#include "pipeline/core/error.h"

namespace recon {

const std::vector<StageIdentity>& StageTable() {
  static const std::vector<StageIdentity> table = {
#define RECON_STAGE_ROW(id, name, folder, binary) {StageId::id, #name, folder, binary},
      RECON_STAGE_TABLE(RECON_STAGE_ROW)
#undef RECON_STAGE_ROW
  };
  return table;
}

size_t StageIndex(StageId id) { return static_cast<size_t>(id); }

const StageIdentity& Identity(StageId id) {
  const auto& t = StageTable();
  RECON_CHECK(StageIndex(id) < t.size());
  return t[StageIndex(id)];
}

std::optional<StageId> FindStageId(const std::string& name) {
  for (const auto& s : StageTable())
    if (s.name == name) return s.id;
  return std::nullopt;
}

std::vector<std::string> StageNames() {
  std::vector<std::string> n;
  for (const auto& s : StageTable()) n.push_back(s.name);
  return n;
}

}  // namespace recon
