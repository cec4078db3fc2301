// Every stage's definition, in the order of the stage table (pipeline/stage/stage_table.h). The
// driver sits above the stages (DESIGN.md: stages -> driver): only it includes their headers.
#pragma once

#include <vector>

#include "pipeline/stage/stage.h"

namespace recon {

const StageDef& StageDefinition(StageId id);
// All stages in run order.
const std::vector<const StageDef*>& AllStageDefs();

}  // namespace recon
