// Eight bodies' doubles in one GCC vector (V8), and the shuffles between the stored
// layouts (Vec3 triplets, quaternion quadruples) and per-component vectors: the
// integrators' eight-wide loops (solver/sphere_forces.cpp, solver/system.cpp). GCC lowers V8 to
// AVX-512, AVX2 or SSE, whatever the build targets; the arithmetic is IEEE per lane,
// so a lane gives the bits of the scalar code that does the same operations.
#pragma once
#if defined(__GNUC__) && !defined(__clang__)
// V8 is passed between inline functions only; without AVX-512 GCC notes that the ABI
// of 64-byte vectors differs: no call crosses a translation unit.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
#include <cmath>
#include <cstring>

namespace tangle {

using V8 = double __attribute__((vector_size(64)));

inline V8 load8(const double* p) {
  V8 r;
  std::memcpy(&r, p, sizeof r);
  return r;
}
inline void store8(double* p, const V8& a) { std::memcpy(p, &a, sizeof a); }

// Eight Vec3 stored as 24 doubles (a, b, c) -> the x, y and z of the eight.
inline void split3(const V8& a, const V8& b, const V8& c, V8& x, V8& y, V8& z) {
  const V8 tx = __builtin_shufflevector(a, b, 0, 3, 6, 9, 12, 15, 0, 0);
  const V8 ty = __builtin_shufflevector(a, b, 1, 4, 7, 10, 13, 0, 0, 0);
  const V8 tz = __builtin_shufflevector(a, b, 2, 5, 8, 11, 14, 0, 0, 0);
  x = __builtin_shufflevector(tx, c, 0, 1, 2, 3, 4, 5, 10, 13);
  y = __builtin_shufflevector(ty, c, 0, 1, 2, 3, 4, 8, 11, 14);
  z = __builtin_shufflevector(tz, c, 0, 1, 2, 3, 4, 9, 12, 15);
}
// Eight quaternions stored as 32 doubles (x y z w each) <-> their four components.
inline void split4(const V8* q, V8& x, V8& y, V8& z, V8& w) {
  const V8 xy01 = __builtin_shufflevector(q[0], q[1], 0, 4, 8, 12, 1, 5, 9, 13);
  const V8 xy23 = __builtin_shufflevector(q[2], q[3], 0, 4, 8, 12, 1, 5, 9, 13);
  const V8 zw01 = __builtin_shufflevector(q[0], q[1], 2, 6, 10, 14, 3, 7, 11, 15);
  const V8 zw23 = __builtin_shufflevector(q[2], q[3], 2, 6, 10, 14, 3, 7, 11, 15);
  x = __builtin_shufflevector(xy01, xy23, 0, 1, 2, 3, 8, 9, 10, 11);
  y = __builtin_shufflevector(xy01, xy23, 4, 5, 6, 7, 12, 13, 14, 15);
  z = __builtin_shufflevector(zw01, zw23, 0, 1, 2, 3, 8, 9, 10, 11);
  w = __builtin_shufflevector(zw01, zw23, 4, 5, 6, 7, 12, 13, 14, 15);
}
inline void join4(const V8& x, const V8& y, const V8& z, const V8& w, V8* q) {
  const V8 xz_lo = __builtin_shufflevector(x, z, 0, 8, 1, 9, 2, 10, 3, 11);  // x0 z0 x1 z1 ..
  const V8 xz_hi = __builtin_shufflevector(x, z, 4, 12, 5, 13, 6, 14, 7, 15);
  const V8 yw_lo = __builtin_shufflevector(y, w, 0, 8, 1, 9, 2, 10, 3, 11);
  const V8 yw_hi = __builtin_shufflevector(y, w, 4, 12, 5, 13, 6, 14, 7, 15);
  q[0] = __builtin_shufflevector(xz_lo, yw_lo, 0, 8, 1, 9, 2, 10, 3, 11);
  q[1] = __builtin_shufflevector(xz_lo, yw_lo, 4, 12, 5, 13, 6, 14, 7, 15);
  q[2] = __builtin_shufflevector(xz_hi, yw_hi, 0, 8, 1, 9, 2, 10, 3, 11);
  q[3] = __builtin_shufflevector(xz_hi, yw_hi, 4, 12, 5, 13, 6, 14, 7, 15);
}
// Per-body coefficients c0..c7 -> their pattern over the 24 doubles of eight Vec3.
inline void spread3(const V8& c, V8& a, V8& b, V8& d) {
  a = __builtin_shufflevector(c, c, 0, 0, 0, 1, 1, 1, 2, 2);
  b = __builtin_shufflevector(c, c, 2, 3, 3, 3, 4, 4, 4, 5);
  d = __builtin_shufflevector(c, c, 5, 5, 6, 6, 6, 7, 7, 7);
}

// The x, y and z of eight -> eight Vec3 stored as 24 doubles (split3's inverse).
inline void join3(const V8& x, const V8& y, const V8& z, V8& a, V8& b, V8& c) {
  const V8 xy = __builtin_shufflevector(x, y, 0, 8, 1, 9, 2, 10, 3, 11);   // x0 y0 x1 y1 ..
  const V8 xy2 = __builtin_shufflevector(x, y, 4, 12, 5, 13, 6, 14, 7, 15);
  // a = x0 y0 z0 x1 y1 z1 x2 y2
  a = __builtin_shufflevector(xy, z, 0, 1, 8, 2, 3, 9, 4, 5);
  // b = z2 x3 y3 z3 x4 y4 z4 x5
  const V8 t = __builtin_shufflevector(xy, xy2, 6, 7, 8, 9, 10, 11, 0, 0);  // x3 y3 x4 y4 x5 y5
  b = __builtin_shufflevector(t, z, 10, 0, 1, 11, 2, 3, 12, 4);
  // c = y5 z5 x6 y6 z6 x7 y7 z7
  c = __builtin_shufflevector(xy2, z, 3, 13, 4, 5, 14, 6, 7, 15);
}

// Correctly rounded square root, of a double or per lane (the bits of std::sqrt).
inline double sqrt_of(double x) { return std::sqrt(x); }
// (Per lane: one root per body in the rotor's renormalisation. _mm512_sqrt_pd trips
// GCC 12's false -Wmaybe-uninitialized of its masked builtins, bug 105593.)
inline V8 sqrt_of(const V8& a) {
  V8 r = {};
  for (int k = 0; k < 8; ++k) r[k] = std::sqrt(a[k]);
  return r;
}

}  // namespace tangle
