// libFuzzer target: the laser scan and point cloud readers (pipeline/sources/laser_scan.h: uos .3d,
// .pose, .frames, KITTI .bin, .xyz, PCD and PLY through PCL; pipeline/io/ply.h: the map PLY reader).
// The first byte picks the format, the rest is the file.
#include "fuzz/fuzz_file.h"
#include "pipeline/core/error.h"
#include "pipeline/io/ply.h"
#include "pipeline/sources/laser_scan.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static const char* const kNames[] = {"scan000.3d", "scan000.pose", "scan000.frames", "scan.bin",
                                       "scan.xyz",   "scan.pcd",     "scan.ply",       "map.ply"};
  const int kind = data[0] % 8;
  const std::string path = recon_fuzz::WriteScratch(kNames[kind], data + 1, size - 1);
  try {
    switch (kind) {
      case 1:
        recon::ReadUosPoseFile(path);
        break;
      case 2:
        recon::ReadUosFramesFile(path);
        break;
      case 7:
        recon::ReadPlyPointCloud(path);
        recon::ReadPlyMesh(path);
        break;
      default:
        recon::ReadLaserScan(path);
    }
  } catch (const recon::ReconError&) {
  }
  return 0;
}
