#!/usr/bin/env bash
# What other tools read from one of our depth EXRs (10_frames/depth/*.exr, io/exr_depth.h), against
# the depth it was made from: the session's 16-bit source PNG / scale (extract_frames copies it
# without resampling when the camera has no distortion, e.g. the synthetic sessions).
#   bash benchmarks/runtime/exr_readers.sh EXR [SOURCE_PNG] [SCALE=5000]
# Readers: OpenCV (cv2.imread IMREAD_UNCHANGED with OPENCV_IO_ENABLE_OPENEXR=1), imageio (its
# FreeImage plugin), the OpenEXR C++ API (Imf::InputFile, float channel; Imf::RgbaInputFile, the
# half-float RGBA interface viewers use). Prints a markdown table: what each read, over the pixels
# the PNG holds a depth for, the largest difference to PNG / SCALE, and the pixels read as 0.
set -euo pipefail
exr=$1 png=${2:-} scale=${3:-5000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The OpenEXR C++ readers, built here (no Python binding in Debian 12): raw float32 files out.
cat >"$tmp/rd.cc" <<'CC'
#include <ImfArray.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfInputFile.h>
#include <ImfRgbaFile.h>
#include <ImfStringAttribute.h>
#include <cstdio>
#include <vector>
int main(int, char** argv) {
  Imf::InputFile in(argv[1]);
  const Imath::Box2i dw = in.header().dataWindow();
  const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
  for (auto it = in.header().begin(); it != in.header().end(); ++it)
    if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute()))
      std::printf("attribute %s: %s\n", it.name(), s->value().c_str());
  for (auto it = in.header().channels().begin(); it != in.header().channels().end(); ++it)
    std::printf("channel %s\n", it.name());
  std::vector<float> y(size_t(w) * h);
  Imf::FrameBuffer fb;
  fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(y.data()), 4, 4 * size_t(w)));
  in.setFrameBuffer(fb);
  in.readPixels(dw.min.y, dw.max.y);
  FILE* f = std::fopen(argv[2], "wb");
  std::fwrite(y.data(), 4, y.size(), f);
  std::fclose(f);
  Imf::RgbaInputFile rgba(argv[1]);
  Imf::Array2D<Imf::Rgba> px(h, w);
  rgba.setFrameBuffer(&px[0][0], 1, w);
  rgba.readPixels(dw.min.y, dw.max.y);
  std::vector<float> r(size_t(w) * h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) r[size_t(v) * w + u] = px[v][u].r;
  f = std::fopen(argv[3], "wb");
  std::fwrite(r.data(), 4, r.size(), f);
  std::fclose(f);
  std::printf("size %d %d\n", w, h);
}
CC
g++ -O1 -std=c++17 -I/usr/include/OpenEXR -I/usr/include/Imath "$tmp/rd.cc" -o "$tmp/rd" -lOpenEXR -lImath
"$tmp/rd" "$exr" "$tmp/y.f32" "$tmp/rgba.f32" >"$tmp/hdr.txt"
grep -v '^size' "$tmp/hdr.txt" | sed 's/^/    /'
OPENCV_IO_ENABLE_OPENEXR=1 /usr/bin/python3 - "$exr" "$png" "$scale" "$tmp" <<'PY'
import sys, warnings
import numpy as np, cv2, imageio
exr, png, scale, tmp = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
w, h = map(int, [l for l in open(tmp + '/hdr.txt') if l.startswith('size')][0].split()[1:])
reads = {}
reads['OpenCV %s cv2.imread(IMREAD_UNCHANGED)' % cv2.__version__] = cv2.imread(exr, cv2.IMREAD_UNCHANGED)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter('always')
    im = np.asarray(imageio.imread(exr))
reads['imageio %s imread (FreeImage)%s' % (imageio.__version__, ''.join('; warns "%s"' % c.message for c in caught))] = im
reads['OpenEXR C++ InputFile, float Y'] = np.fromfile(tmp + '/y.f32', np.float32).reshape(h, w)
reads['OpenEXR C++ RgbaInputFile, R (half)'] = np.fromfile(tmp + '/rgba.f32', np.float32).reshape(h, w)
truth = cv2.imread(png, cv2.IMREAD_UNCHANGED).astype(np.float64) / scale if png else reads['OpenEXR C++ InputFile, float Y'].astype(np.float64)
valid = truth > 0
print('\n%s: %d x %d, %d pixels with depth %.4f .. %.4f m (truth: %s)\n' % (exr, w, h, valid.sum(), truth[valid].min(), truth[valid].max(),
      '%s / %g' % (png, scale) if png else 'the float Y channel'))
print('| reader | dtype, shape | median of valid pixels [m] | max abs difference to truth [m] | valid pixels read as 0 |')
print('|---|---|---|---|---|')
for name, a in reads.items():
    a = np.asarray(a)
    d = a if a.ndim == 2 else a[..., 0]
    print('| %s | %s %s | %.6f | %.3g | %d |' % (name, a.dtype, 'x'.join(map(str, a.shape)), np.median(d[valid]),
          np.abs(d[valid].astype(np.float64) - truth[valid]).max(), int((d[valid] == 0).sum())))
PY
