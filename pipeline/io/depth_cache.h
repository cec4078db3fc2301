// Decoded depth images kept in memory between the stages of one process (`recon run` runs
// cache_features, filter_correspondences, align_pairs, ... in one process, and each of them reads
// every frame's depth EXR; decoding into fresh memory, as each cached image is, costs more than
// twice decoding into memory used before: benchmarks/runtime/results/2026-12-18-figures-from-
// comments.md). Results never depend on it: an entry is the bit-exact decoded file, keyed by the
// file's path, size and modification time (ns).
// Images are shared, not copied: a hit returns a cv::Mat header on the cached pixels (a copy per
// read, into freshly faulted pages, was a noticeable share of the odometry chain's CPU time).
// Treat what it returns as read-only; clone() before writing into it. Every consumer in the
// pipeline takes depth as const cv::Mat&.
// Policy: entries are added until the budget is full and then kept (no eviction), which suits the
// stages' repeated in-order scans: the first frames of a session longer than the budget are served
// from memory, the rest decoded each time. The driver clears it between sessions.
// Budget: job.depth_cache_mb (pipeline/config/job.h); 0 (the default for tools and tests that do
// not set it) disables it. Thread safe.
#pragma once

#include <cstddef>
#include <opencv2/core.hpp>
#include <string>

namespace recon {

void SetDepthCacheBudget(size_t bytes);  // clears the cache; 0 = off
size_t DepthCacheBytes();                // bytes held now

// ReadDepthExr(path) through the cache: CV_32FC1 metres, shared with the cache (read-only, see
// above). Throws as ReadDepthExr does.
cv::Mat ReadDepthExrCached(const std::string& path);
// Drops the entry of `path` (WriteDepthExr calls it before replacing a file).
void ForgetCachedDepth(const std::string& path);

}  // namespace recon
