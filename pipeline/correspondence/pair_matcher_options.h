// Field table of PairChainOptions (pair_matcher.h; config/options.h Visit convention). Its two
// sections sit directly in the enclosing section (stages.filter_correspondences.matching, .filters).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/correspondence/filter_chain_options.h"
#include "pipeline/correspondence/matching_options.h"
#include "pipeline/correspondence/pair_matcher.h"

namespace recon {

template <class V> void Visit(V& v, PairChainOptions& o) {
  v.Section("matching", o.matching, "descriptor matching");
  v.Section("filters", o.filters, "the correspondence filter chain");
}

}  // namespace recon
