// 16-bit floats as safetensors stores them: IEEE 754 binary16 (F16) and bfloat16 (BF16, the top half of a
// float32), converted to and from float32 bit by bit, independent of the compiler's and CPU's half support.
// Pure functions: safe to call from any thread.
#ifndef SPARSEPLAN_CORE_IO_FLOAT16_H_
#define SPARSEPLAN_CORE_IO_FLOAT16_H_

#include <cstdint>

namespace sparseplan::io {

// float32 -> binary16 bits, rounding to nearest even, subnormals included. Magnitudes >= 65520 become
// infinity of the same sign; a NaN stays a (quiet) NaN with its sign and top payload bits.
uint16_t FloatToHalf(float f);
// binary16 bits -> float32; exact for every value (NaN payloads keep their bits).
float HalfToFloat(uint16_t h);

// float32 -> bfloat16 bits, rounding to nearest even (so values near FLT_MAX round to infinity); a NaN
// stays a (quiet) NaN with its sign.
uint16_t FloatToBFloat16(float f);
// bfloat16 bits -> float32; exact.
float BFloat16ToFloat(uint16_t b);

}  // namespace sparseplan::io

#endif  // SPARSEPLAN_CORE_IO_FLOAT16_H_
