// Image-style resampling with PyTorch's F.interpolate semantics (align_corners=False, no antialias).
#ifndef SPARSEPLAN_CORE_OPS_INTERPOLATE_H_
#define SPARSEPLAN_CORE_OPS_INTERPOLATE_H_

#include <cstdint>

namespace sparseplan {

// Bicubic (A = -0.75, border-clamped taps) resize of a channels-last grid src (in_h, in_w, C) to
// dst (out_h, out_w, C). inv_scale_y/x map destination to source: src = (dst + 0.5) * inv_scale - 0.5;
// pass in/out for size mode, or 1/scale_factor for scale-factor mode (DINO's offset trick).
void BicubicResizeHWC(const float* src, int in_h, int in_w, int channels, float* dst, int out_h, int out_w,
                      double inv_scale_y, double inv_scale_x);

// Bilinear resize of planar images src (C, in_h, in_w) to dst (C, out_h, out_w), size mode.
void BilinearResizeCHW(const float* src, int channels, int in_h, int in_w, float* dst, int out_h, int out_w);

}  // namespace sparseplan

#endif  // SPARSEPLAN_CORE_OPS_INTERPOLATE_H_
