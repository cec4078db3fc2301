// Laser scan sources: read one 3-D scan per file into the sensor frame, and list a folder of scans as
// a session (frame_source.h's SessionSource, one FrameRecord per scan with scan_path set).
//
// Sensor frame of every scan returned here: right-handed, metres. Each format keeps its own axes,
// except the uos format, which is converted:
//  - uos (slam6d / 3DTK `.3d`): centimetres, left-handed, x right, y up, z forward. We map a point
//    p_uos to p = S p_uos with S = 0.01 * diag(1, -1, 1): x right, y down, z forward (the camera
//    convention; negating y is the only sign change that makes it right-handed and keeps x and z).
//    Points at the no-return range (about 3276.7 cm) are kept in order but marked invalid. The
//    matrices of `.frames` (slam6d's registration result, OpenGL column-major, last line final, cm)
//    and of `.pose` (odometry: x y z in cm, then theta_x theta_y theta_z in degrees, composed as
//    slam6d's EulerToMatrix4 does: R = Rx Ry Rz) are mapped by the same similarity,
//    M' = S M S^-1 (i.e. D R D with D = diag(1, -1, 1), t' = 0.01 D t), and then re-based so that the
//    first scan is the world (world_from_scan_i = M'_0^-1 M'_i).
//  - KITTI `.bin`: float32 x y z reflectance, metres, Velodyne frame (x forward, y left, z up).
//  - `.xyz` / `.txt`: "x y z [intensity]" per line, metres, '#' comments; the file's own frame.
//  - `.pcd` / `.ply` (PCL I/O): fields x y z, and `intensity` and `ring` when present; organised when
//    the cloud's height > 1; NaN points are invalid.
//  - `points` sessions (sparse feature-point images): "x y z" per line, metres, any of the text names.
// Timestamps: these formats carry none per scan, so frame i gets i seconds.
// All readers throw InputError naming the file.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/core/types.h"
#include "pipeline/sources/frame_source.h"

namespace recon {

struct LaserScan {
  std::vector<Eigen::Vector3f> points;  // sensor frame, metres (see the header comment for each format's axes)
  std::vector<uint8_t> valid;           // 1 = a return, 0 = no return / NaN (the point then keeps the reported
                                        // position when finite, e.g. uos: along the beam at 32.767 m; else 0)
  std::vector<float> intensity;         // per point when the file has it, else empty
  std::vector<int> ring;                // beam index per point when the file has a ring field, else empty
  int width = 0;                        // organised clouds: columns (width * height == size); else size
  int height = 1;                       // > 1 only for organised clouds (PCD/PLY with height > 1)
  int line_length = 0;                  // points per 2-D scan line in scanner order (uos header), 0 = unknown
  size_t size() const { return points.size(); }
  size_t CountValid() const;
};

// uos no-return range and the tolerance around it, cm.
inline constexpr double kUosNoReturnRangeCm = 3276.7;
inline constexpr double kUosNoReturnToleranceCm = 2.0;

// Reads one scan; the format from the extension (.3d uos, .bin KITTI, .xyz/.txt text, .pcd, .ply).
LaserScan ReadLaserScan(const std::string& path);
LaserScan ReadUosScan(const std::string& path);
LaserScan ReadKittiBin(const std::string& path);
LaserScan ReadXyzText(const std::string& path);
LaserScan ReadPclCloud(const std::string& path);  // .pcd or .ply

// Writes a scan in the uos format (cm, left-handed, header "<line_length> x <lines - 1>" when
// line_length > 0); invalid points are written at the no-return range along their beam (+z if none). For round trips
// and for feeding slam6d.
void WriteUosScan(const std::string& path, const LaserScan& scan);

// slam6d pose files, converted to our frame (see above) but not re-based. Throw InputError.
Rigid3d ReadUosPoseFile(const std::string& path);    // .pose
Rigid3d ReadUosFramesFile(const std::string& path);  // .frames: the last line
// The uos similarity applied to a slam6d 4x4 (cm, left-handed): D R D, 0.01 D t.
Rigid3d UosMatrixToRigid(const Eigen::Matrix4d& m_uos_cm);

// Sessions. "uos": scanNNN.3d (sorted by name) with optional scanNNN.pose (odometry) and
// scanNNN.frames (reference poses); "clouds": every .pcd/.ply/.xyz/.txt/.bin file of the folder;
// "points": every .txt/.xyz/.pts file of the folder. Throw InputError on a missing folder or
// a folder without scans.
SessionSource OpenUosFolder(const std::string& root);
SessionSource OpenCloudFolder(const std::string& root);
SessionSource OpenPointsFolder(const std::string& root);
// Reads the scan of a laser FrameRecord according to the session type ("points" files are x y z text).
LaserScan LoadScan(const SessionSource& session, const FrameRecord& frame);

}  // namespace recon
