// A laser frame of 10_frames as a place-recognition scene (pipeline/retrieval/place_db.h): its
// points (laser/NNNNNN.points.f32), return mask (laser/NNNNNN.mask.png) and 8-bit bearing-angle image
// (the frame's colour file). Header only, beside laser_frame_files.h: `recon places` and
// refine_bundle's laser loops build their scenes with this one function.
#pragma once

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>
#include <string>

#include "pipeline/core/error.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/frame_index.h"
#include "pipeline/retrieval/place_db.h"
#include "stages/extract_frames/laser_frame_files.h"

namespace recon {

inline std::string LaserMaskFile(frame_id_t id) { return fmt::format("laser/{:06}.mask.png", id); }

// Throws InputError naming the file when an image cannot be read.
inline cv::Mat ReadLaserFrameImage(const std::string& path, int flags) {
  cv::Mat m = cv::imread(path, flags);
  if (m.empty()) throw InputError(path, "cannot read image");
  return m;
}

inline PlaceScene LaserPlaceScene(const std::string& frames_dir, const FrameIndex& index, const FrameEntry& e,
                                  const PlaceDbOptions& o, const std::string& session) {
  const cv::Mat points = ReadLaserPoints(frames_dir, index, e);
  const cv::Mat mask = ReadLaserFrameImage(JoinPath(frames_dir, LaserMaskFile(e.id)), cv::IMREAD_GRAYSCALE);
  const cv::Mat ba = ReadLaserFrameImage(JoinPath(frames_dir, e.color_file), cv::IMREAD_GRAYSCALE);
  return MakePlaceScene(points, mask, ba, o, session, int(e.id));
}

}  // namespace recon
