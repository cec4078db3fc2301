// TUM RGB-D trajectory text files: one pose per line, "timestamp tx ty tz qx qy qz qw".
//
// timestamp: seconds (double). t: metres. Quaternion order in the file is x, y, z, w (scalar last,
// as in the TUM benchmark tools and evo). Poses are world_from_cam (camera-to-world): t is the
// camera centre in world coordinates. Lines starting with '#' and blank lines are ignored.
// Thread safe (no shared state).
#pragma once

#include <string>
#include <vector>

#include "pipeline/core/types.h"

namespace recon {

struct StampedPose {
  double timestamp_s = 0.0;  // source timestamp, seconds
  Rigid3d world_from_cam;    // camera-to-world
};

// Reads a TUM trajectory in file order (not re-sorted). The quaternion is normalised on read; its
// sign is kept as written. Throws InputError(path, "line N: ...") on a line that does not hold
// exactly 8 finite numbers or whose quaternion has zero norm, and InputError(path, ...) when the
// file cannot be opened.
std::vector<StampedPose> ReadTumTrajectory(const std::string& path);

// Writes poses as "timestamp tx ty tz qx qy qz qw": timestamp "%.6f" (microseconds, as TUM), the
// translation "%.10f" (round trip better than 1e-9 m at any magnitude), the quaternion "%.12f".
// header_comment (may contain newlines) is written as '#' lines before the column header line
// "# timestamp tx ty tz qx qy qz qw". Atomic (temp file + rename, io/file_util.h); throws
// OutputError(path, reason) when the file cannot be written.
void WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses,
                        const std::string& header_comment = "");

// The text WriteTumTrajectory writes (for tests and for writers that bundle it elsewhere).
std::string FormatTumTrajectory(const std::vector<StampedPose>& poses, const std::string& header_comment = "");

}  // namespace recon
