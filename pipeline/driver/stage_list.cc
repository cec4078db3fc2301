#include "pipeline/driver/stage_list.h"

#include "pipeline/core/error.h"
#include "stages/align_pairs/align_pairs.h"
#include "stages/cache_features/cache_features.h"
#include "stages/calibrate_extrinsics/calibrate_extrinsics.h"
#include "stages/extract_frames/extract_frames.h"
#include "stages/filter_correspondences/filter_correspondences.h"
#include "stages/fuse_map/fuse_map.h"
#include "stages/refine_bundle/refine_bundle.h"

namespace recon {

const StageDef& StageDefinition(StageId id) {
  const StageDef* def = nullptr;
  switch (id) {
    case StageId::kCalibrateExtrinsics:
      def = &CalibrateExtrinsicsStage();
      break;
    case StageId::kExtractFrames:
      def = &ExtractFramesStage();
      break;
    case StageId::kCacheFeatures:
      def = &CacheFeaturesStage();
      break;
    case StageId::kFilterCorrespondences:
      def = &FilterCorrespondencesStage();
      break;
    case StageId::kAlignPairs:
      def = &AlignPairsStage();
      break;
    case StageId::kRefineBundle:
      def = &RefineBundleStage();
      break;
    case StageId::kFuseMap:
      def = &FuseMapStage();
      break;
  }
  RECON_CHECK(def != nullptr && def->id == id);
  return *def;
}

const std::vector<const StageDef*>& AllStageDefs() {
  static const std::vector<const StageDef*> defs = [] {
    std::vector<const StageDef*> v;
    for (const StageIdentity& s : StageTable()) v.push_back(&StageDefinition(s.id));
    return v;
  }();
  return defs;
}

}  // namespace recon
