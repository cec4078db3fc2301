// Field table of SurfOptions (surf.h; config/options.h Visit convention).
#pragma once

#include "pipeline/config/options.h"
#include "pipeline/features/surf.h"

namespace recon {

template <class V> void Visit(V& v, SurfOptions& o) {
  v("pyramid", o.pyramid, "", "scale space on a Gaussian image pyramid (false = the paper's growing box filters)");
  v("pre_blur_sigma", o.pre_blur_sigma, "px", "Gaussian blur of the detection image (pyramid only); 0 = none", Min(0));
  v("hessian_threshold", o.hessian_threshold, "", "minimum det(H) response (0..255 intensities, area-normalised)",
    Min(0));
  v("octaves", o.octaves, "", "number of octaves", Min(1));
  v("intervals", o.intervals, "", "filter sizes per octave", Min(3));
  v("initial_step", o.initial_step, "px", "sampling step of octave 0 (doubles every octave)", Min(1));
  v("max_interp_offset", o.max_interp_offset, "steps", "reject maxima the quadratic fit moves farther", Positive());
  v("scale_dependent_weight", o.scale_dependent_weight, "", "Dxy weight 0.9 scaled by the filters' moment ratio");
  v("edge_ratio", o.edge_ratio, "", "reject edge-like maxima with trace^2/det > (r+1)^2/r; 0 = off", Min(0));
  v("mirror_border", o.mirror_border, "",
    "box filters see the image mirrored beyond its border (maxima up to border_margin)");
  v("border_margin", o.border_margin, "px", "min distance of a maximum from the image border (level px)", Range(0, 64));
  v("upright", o.upright, "", "U-SURF: no orientation, upright descriptor");
  v("gradients_from_levels", o.gradients_from_levels, "",
    "orientation and descriptor from the gradient of the keypoint's pyramid level (false = Haar wavelets on the "
    "image)");
  v("extended", o.extended, "", "128-value descriptor instead of 64");
  v("msurf", o.msurf, "", "M-SURF descriptor window (24 s, overlapping sub-regions) instead of the paper's 20 s");
}

}  // namespace recon
