#include "core/io/float16.h"

#include <bit>
#include <cmath>

namespace sparseplan::io {
namespace {

float BitsToFloat(uint32_t u) { return std::bit_cast<float>(u); }
uint32_t FloatToBits(float f) { return std::bit_cast<uint32_t>(f); }

}  // namespace

uint16_t FloatToHalf(float f) {
  const uint32_t x = FloatToBits(f);
  const uint16_t sign = static_cast<uint16_t>((x >> 16) & 0x8000);
  const uint32_t a = x & 0x7fffffff;
  if (a >= 0x7f800000) {
    if (a == 0x7f800000) return sign | 0x7c00;
    // Keep the top payload bits but force the quiet bit, so a NaN can never collapse into infinity.
    return static_cast<uint16_t>(sign | 0x7e00 | ((a >> 13) & 0x3ff));
  }
  if (a >= 0x477ff000) return sign | 0x7c00;  // >= 65520 rounds (ties-to-even) past 65504 to infinity
  if (a >= 0x38800000) {                      // normal half: |f| >= 2^-14
    uint32_t h = ((((a >> 23) - 127 + 15) << 10) | ((a >> 13) & 0x3ff));
    const uint32_t rem = a & 0x1fff;
    if (rem > 0x1000 || (rem == 0x1000 && (h & 1))) ++h;  // a mantissa carry bumps the exponent, as it should
    return static_cast<uint16_t>(sign | h);
  }
  if (a <= 0x33000000) return sign;  // <= 2^-25: ties to even give zero
  // Subnormal half: value / 2^-24 = mantissa * 2^(exp - 126), with shift in [14, 24].
  const uint32_t mant = (a & 0x7fffff) | 0x800000;
  const uint32_t shift = 126 - (a >> 23);
  uint32_t h = mant >> shift;
  const uint32_t rem = mant & ((1u << shift) - 1);
  const uint32_t half = 1u << (shift - 1);
  if (rem > half || (rem == half && (h & 1))) ++h;  // may round up into the smallest normal (0x0400)
  return static_cast<uint16_t>(sign | h);
}

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
  const uint32_t e = (h >> 10) & 0x1f;
  const uint32_t m = h & 0x3ff;
  if (e == 0) {
    // Zero or subnormal: m * 2^-24 is exact in float.
    const float v = std::ldexp(static_cast<float>(m), -24);
    return sign ? -v : v;
  }
  if (e == 31) return BitsToFloat(sign | 0x7f800000 | (m << 13));
  return BitsToFloat(sign | ((e - 15 + 127) << 23) | (m << 13));
}

uint16_t FloatToBFloat16(float f) {
  const uint32_t x = FloatToBits(f);
  // Rounding could carry a NaN's payload into infinity; keep it NaN by forcing the quiet bit instead.
  if ((x & 0x7fffffff) > 0x7f800000) return static_cast<uint16_t>((x >> 16) | 0x0040);
  const uint32_t lsb = (x >> 16) & 1;
  return static_cast<uint16_t>((x + 0x7fff + lsb) >> 16);
}

float BFloat16ToFloat(uint16_t b) { return BitsToFloat(static_cast<uint32_t>(b) << 16); }

}  // namespace sparseplan::io
