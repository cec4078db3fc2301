#!/usr/bin/env bash
# Seed corpora of the fuzz targets from real files: PNGs and JPEGs of ../shared/data, the job
# files of config/, the TUM list files. Usage: fuzz/seed_corpora.sh OUT_DIR SHARED_DATA
set -euo pipefail
OUT=$1
DATA=$2
mkdir -p "$OUT"/{png_fuzz,jpeg_fuzz,job_fuzz,tum_list_fuzz,exr_fuzz,laser_scan_fuzz,artifact_fuzz,manifest_fuzz}
# Committed small seeds (real artifacts of a 9-frame run, tiny EXRs): fuzz/seeds/<target>/
for d in fuzz/seeds/*/; do cp "$d"* "$OUT/$(basename "$d")/"; done
tum=$DATA/tum_fr1_desk_9frames
if [[ -d $tum ]]; then
  ls "$tum"/rgb/*.png | head -2 | xargs -I{} cp {} "$OUT/png_fuzz/"
  for f in $(ls "$tum"/depth/*.png | head -2); do cp "$f" "$OUT/png_fuzz/depth_$(basename "$f")"; done
  # list seeds: associations (or rgb) text, a 0x00 byte, then depth / ground truth text
  { cat "$tum/associations.txt"; printf '\0'; head -40 "$tum/groundtruth.txt"; } > "$OUT/tum_list_fuzz/assoc_gt"
  { cat "$tum/rgb.txt"; printf '\0'; cat "$tum/depth.txt"; } > "$OUT/tum_list_fuzz/rgb_depth"
fi
[[ -d $DATA/open3d_testdata_rgbd ]] && cp "$DATA"/open3d_testdata_rgbd/color/0000[01].jpg "$OUT/jpeg_fuzz/"
# laser seeds: the format byte (fuzz/laser_scan_fuzz.cc) then the head of a real file
seed_laser() { { printf "\\$(printf '%03o' "$1")"; head -c 65536 "$2"; } > "$OUT/laser_scan_fuzz/$3"; }
uos=$DATA/3dtk_slam6d_example_scans
if [[ -d $uos ]]; then
  seed_laser 0 "$uos/scan000.3d" uos_3d
  seed_laser 1 "$uos/scan000.pose" uos_pose
  seed_laser 2 "$uos/scan000.frames" uos_frames
fi
[[ -f $DATA/kitti_object_velodyne_camera/velodyne/000000.bin ]] &&
  seed_laser 3 "$DATA/kitti_object_velodyne_camera/velodyne/000000.bin" kitti_bin
[[ -f $DATA/pjlab_lidar_camera_calib/1/calib.pcd ]] && seed_laser 5 "$DATA/pjlab_lidar_camera_calib/1/calib.pcd" pcd
{ printf '\004'; printf '%s\n' '0.5 1.0 2.0' '0.6 1.1 2.1 7'; } > "$OUT/laser_scan_fuzz/xyz"
ply_head='ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n'
for k in 6 7; do
  { printf "\\$(printf '%03o' $k)"; printf "${ply_head}element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    head -c 24 /dev/zero; printf '\003'; head -c 12 /dev/zero; } > "$OUT/laser_scan_fuzz/ply_$k"
done
cp config/jobs/*.yaml "$OUT/job_fuzz/" 2>/dev/null || true
cp config/defaults.yaml "$OUT/job_fuzz/"
echo "seed corpora in $OUT: $(ls "$OUT"/* | wc -l) entries"
