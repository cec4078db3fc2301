#!/usr/bin/env bash
# Seed corpora of the fuzz targets from real files: PNGs and JPEGs of ../shared/data, the job
# files of config/, the TUM list files. Usage: fuzz/seed_corpora.sh OUT_DIR SHARED_DATA
set -euo pipefail
OUT=$1
DATA=$2
mkdir -p "$OUT"/{png_fuzz,jpeg_fuzz,job_fuzz,tum_list_fuzz}
tum=$DATA/tum_fr1_desk_9frames
if [[ -d $tum ]]; then
  ls "$tum"/rgb/*.png | head -2 | xargs -I{} cp {} "$OUT/png_fuzz/"
  for f in $(ls "$tum"/depth/*.png | head -2); do cp "$f" "$OUT/png_fuzz/depth_$(basename "$f")"; done
  # list seeds: associations (or rgb) text, a 0x00 byte, then depth / ground truth text
  { cat "$tum/associations.txt"; printf '\0'; head -40 "$tum/groundtruth.txt"; } > "$OUT/tum_list_fuzz/assoc_gt"
  { cat "$tum/rgb.txt"; printf '\0'; cat "$tum/depth.txt"; } > "$OUT/tum_list_fuzz/rgb_depth"
fi
[[ -d $DATA/open3d_testdata_rgbd ]] && cp "$DATA"/open3d_testdata_rgbd/color/0000[01].jpg "$OUT/jpeg_fuzz/"
cp config/jobs/*.yaml "$OUT/job_fuzz/" 2>/dev/null || true
cp config/defaults.yaml "$OUT/job_fuzz/"
echo "seed corpora in $OUT: $(ls "$OUT"/* | wc -l) entries"
