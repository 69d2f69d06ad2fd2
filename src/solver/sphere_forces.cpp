// Contact forces of a system whose particles are all single spheres (issue 2's dense
// packings): the pair loop, the wall loop and the deterministic gather, with the
// step's second half kick folded into the gather.
//
// A translation unit of its own: inside system.cpp, with the generic narrow phase,
// GCC's inline-growth limits were reached and the law, rotate_between and Eigen's
// 3-vector helpers were called out of line (measured: 182 -> 164 ns per
// particle-step just from raising the limits). Here the loop is small enough to be
// inlined whole.
//
// Rows come in two layouts (contact_set.hpp): without rolling friction the lean one
// (TangentialHistory, SphereOutput: 104 B per row, not 144), with it the full one.
// GCC 12's AVX-512 headers warn of an uninitialised pass-through operand of their
// masked builtins (_mm512_undefined_pd, GCC bug 105593): a false positive.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
// The eight-double vectors (V8) of the kick-drift are passed between inline functions
// of this file only; without AVX-512 GCC warns that their ABI differs: no call crosses
// a translation unit.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "kernels/contact_law.hpp"
#include "kernels/rigid_body.hpp"
#include "kernels/lanes8.hpp"
#include "solver/cost_split.hpp"
#include "solver/parallel.hpp"
#include "solver/system.hpp"

namespace tangle {

namespace {

// L touching lean rows with tangential memory and no rolling friction, as the lanes
// of vector registers (LaneIsa: 8 with AVX-512, 4 with AVX2): the contact geometry,
// the kinematics and contact_force<true, false> (kernels/contact_law.hpp) written out
// lane-wise, with its two branches (the flipped
// normal of rotate_between, the Coulomb saturation) as selects. The same formulas,
// the same order of operations in every lane (no FMA: -ffp-contract=off), so a lane's
// result is a function of its own row only.
#if defined(__AVX512F__) && !defined(TANGLE_SPHERE_AVX2)
#define TANGLE_SPHERE_LANES 1
struct LaneIsa {  // eight lanes of an AVX-512 register
  using V = __m512d;
  using M = __mmask8;
  static constexpr int L = 8;
  static V bc(double s) { return _mm512_set1_pd(s); }
  static V zero() { return _mm512_setzero_pd(); }
  static V sqrt(V a) { return _mm512_sqrt_pd(a); }
  static V max(V a, V b) { return _mm512_max_pd(a, b); }
  static M le(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ); }
  static M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
  static M ne(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_NEQ_OQ); }
  static V sel(M m, V a, V b) { return _mm512_mask_blend_pd(m, b, a); }  // m ? a : b
  static bool any(M m) { return m != 0; }
};
#elif defined(__AVX2__)
#define TANGLE_SPHERE_LANES 1
struct LaneIsa {  // four lanes of an AVX2 register
  using V = __m256d;
  using M = __m256d;
  static constexpr int L = 4;
  static V bc(double s) { return _mm256_set1_pd(s); }
  static V zero() { return _mm256_setzero_pd(); }
  static V sqrt(V a) { return _mm256_sqrt_pd(a); }
  static V max(V a, V b) { return _mm256_max_pd(a, b); }
  static M le(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
  static M gt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
  static M ne(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_NEQ_OQ); }
  static V sel(M m, V a, V b) { return _mm256_blendv_pd(b, a, m); }  // m ? a : b
  static bool any(M m) { return _mm256_movemask_pd(m) != 0; }
};
#else
#define TANGLE_SPHERE_LANES 0  // no vector ISA: the scalar loop
#endif

#if TANGLE_SPHERE_LANES
// Transposes between rows of four doubles and four lane vectors: rows_to_lanes reads
// row j at r + j stride (32-byte aligned) and gives f[c][j] = row j's element c;
// lanes_to_rows is the inverse, one 4-double row per lane. Only moves: no rounding.
#if defined(__AVX512F__) && !defined(TANGLE_SPHERE_AVX2)
// The shuffle both ways share: from z[j] = (row j | row j + 4) to the four lane vectors,
// and from the four lane vectors to (row j | row j + 4).
inline void transpose8x4(const __m512d z[4], __m512d out[4]) {
  const __m512d t0 = _mm512_unpacklo_pd(z[0], z[1]), t1 = _mm512_unpackhi_pd(z[0], z[1]);
  const __m512d t2 = _mm512_unpacklo_pd(z[2], z[3]), t3 = _mm512_unpackhi_pd(z[2], z[3]);
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  out[0] = _mm512_permutex2var_pd(t0, lo, t2);
  out[1] = _mm512_permutex2var_pd(t1, lo, t3);
  out[2] = _mm512_permutex2var_pd(t0, hi, t2);
  out[3] = _mm512_permutex2var_pd(t1, hi, t3);
}
inline void rows_to_lanes(const double* r, int stride, __m512d f[4]) {
  __m512d z[4];
  for (int j = 0; j < 4; ++j)  // rows j and j + 4 in one register
    z[j] = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(r + j * stride)),
                              _mm256_load_pd(r + (j + 4) * stride), 1);
  transpose8x4(z, f);
}
inline void lanes_to_rows(__m512d f0, __m512d f1, __m512d f2, __m512d f3, __m256d out[8]) {
  const __m512d f[4] = {f0, f1, f2, f3};
  __m512d z[4];
  transpose8x4(f, z);
  for (int j = 0; j < 4; ++j) {
    out[j] = _mm512_castpd512_pd256(z[j]);
    out[j + 4] = _mm512_extractf64x4_pd(z[j], 1);
  }
}
#else
// The 4 x 4 transpose, its own inverse.
inline void transpose4x4(__m256d r0, __m256d r1, __m256d r2, __m256d r3, __m256d out[4]) {
  const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
  const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
  out[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
  out[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
  out[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
  out[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
}
inline void rows_to_lanes(const double* r, int stride, __m256d f[4]) {
  transpose4x4(_mm256_load_pd(r), _mm256_load_pd(r + stride), _mm256_load_pd(r + 2 * stride),
               _mm256_load_pd(r + 3 * stride), f);
}
inline void lanes_to_rows(__m256d f0, __m256d f1, __m256d f2, __m256d f3, __m256d out[4]) {
  transpose4x4(f0, f1, f2, f3, out);
}
#endif

// Three doubles from p into lanes 0-2 of a register, lane 3 zero (a masked load: p may
// be the last element of an array).
inline __m256d load3(const double* p) {
  return _mm256_maskload_pd(p, _mm256_setr_epi64x(-1, -1, -1, 0));
}

struct SphereLanes {
  using V = LaneIsa::V;
  using M = LaneIsa::M;
  static constexpr int L = LaneIsa::L;
  // A touching row is staged as groups of four doubles (one vector store each, 6 or 8
  // per row instead of 21 or 28 scalar stores into lane arrays), and eval transposes
  // the groups into lanes:
  //   D  (d, |d|^2)   V (v_a - v_b, fresh)   WA (w_a, 0)   WB (w_b, 0)
  //   H0 (delta_t, n_prev.x)   H1 (delta_t.z, n_prev)   (the history row, 48 B, as
  //   two overlapping loads)   C0 (r_a, r_b, k_n, eta_n)   C1 (k_t, eta_t, mu, 0)
  enum : int { GD, GV, GWA, GWB, GH0, GH1, GC0, GC1, NG };
  static constexpr int kStride = 4 * NG;
  alignas(64) double rows[L][kStride];
  std::uint32_t row[L];
  double uni[7] = {};  // one type: r_a, r_b, k_n, eta_n, k_t, eta_t, mu for every lane

  template <bool Uniform>
  void load(int j, std::uint32_t k, const Vec3& d, double dist2, double ra, double rb,
            const double* va, const double* vb, const double* wa, const double* wb,
            const TangentialHistory& h, bool was_active, const ContactCoeffs& c) {
    row[j] = k;
    double* r = rows[j];
    _mm256_store_pd(r + 4 * GD, _mm256_setr_pd(d.x(), d.y(), d.z(), dist2));
    // 1.0 or 0.0 by a conversion, not a branch: was_active is a coin toss per row, and
    // GCC compiled the conditional as a jump (callgrind: 1.6 mispredictions per
    // particle-step, half of the step's).
    const __m256d fresh = _mm256_set1_pd(static_cast<double>(!was_active));
    _mm256_store_pd(r + 4 * GV, _mm256_blend_pd(_mm256_sub_pd(load3(va), load3(vb)), fresh, 8));
    _mm256_store_pd(r + 4 * GWA, load3(wa));
    _mm256_store_pd(r + 4 * GWB, load3(wb));
    // A contact new this step starts from delta_t = 0 and n_prev = n (set in eval).
    const double* hp = h.delta_t.data();
    _mm256_store_pd(r + 4 * GH0, _mm256_loadu_pd(hp));
    _mm256_store_pd(r + 4 * GH1, _mm256_loadu_pd(hp + 2));
    if constexpr (!Uniform) {
      _mm256_store_pd(r + 4 * GC0, _mm256_setr_pd(ra, rb, c.kn, c.eta_n));
      _mm256_store_pd(r + 4 * GC1, _mm256_setr_pd(c.kt, c.eta_t, c.mu, 0.0));
    }
  }
  void uniform(double r, const ContactCoeffs& c) {
    const double u[7] = {r, r, c.kn, c.eta_n, c.kt, c.eta_t, c.mu};
    std::copy(u, u + 7, uni);
  }
  void copy_lane(int j, int from) {
    std::copy(rows[from], rows[from] + kStride, rows[j]);
    row[j] = row[from];
  }

  static V sel(M m, V a, V b) { return LaneIsa::sel(m, a, b); }
  static V bc(double s) { return LaneIsa::bc(s); }

  // Evaluates the L lanes; writes the history and output of the first `used` rows.
  template <bool Uniform>
  void eval(double dt, TangentialHistory* hist, SphereOutput* out, int used) const {
    V gd[4], gv[4], gwa[4], gwb[4], gh0[4], gh1[4];
    rows_to_lanes(&rows[0][4 * GD], kStride, gd);
    rows_to_lanes(&rows[0][4 * GV], kStride, gv);
    rows_to_lanes(&rows[0][4 * GWA], kStride, gwa);
    rows_to_lanes(&rows[0][4 * GWB], kStride, gwb);
    rows_to_lanes(&rows[0][4 * GH0], kStride, gh0);
    rows_to_lanes(&rows[0][4 * GH1], kStride, gh1);
    V ra, rb, kn, etan, kt, etat, mu;
    if constexpr (Uniform) {
      ra = bc(uni[0]); rb = bc(uni[1]); kn = bc(uni[2]); etan = bc(uni[3]);
      kt = bc(uni[4]); etat = bc(uni[5]); mu = bc(uni[6]);
    } else {
      V c0[4], c1[4];
      rows_to_lanes(&rows[0][4 * GC0], kStride, c0);
      rows_to_lanes(&rows[0][4 * GC1], kStride, c1);
      ra = c0[0]; rb = c0[1]; kn = c0[2]; etan = c0[3];
      kt = c1[0]; etat = c1[1]; mu = c1[2];
    }
    const V zero = LaneIsa::zero();
    const V dx = gd[0], dy = gd[1], dz = gd[2];
    const V dist = LaneIsa::sqrt(gd[3]);
    const V nx = dx / dist, ny = dy / dist, nz = dz / dist;
    const V delta = (ra + rb) - dist;
    // Lever arms -sa n and sb n (the midpoint contact point, as in the scalar loop).
    const V hd = bc(0.5) * delta;
    const V sa = ra - hd, sb = rb - hd;
    const V cx = sa * gwa[0] + sb * gwb[0];
    const V cy = sa * gwa[1] + sb * gwb[1];
    const V cz = sa * gwa[2] + sb * gwb[2];
    // v_rel = (v_a - v_b) - (sa w_a + sb w_b) x n
    const V vx = gv[0] - (cy * nz - cz * ny);
    const V vy = gv[1] - (cz * nx - cx * nz);
    const V vz = gv[2] - (cx * ny - cy * nx);
    // Eq. (5)
    const V vn = (vx * nx + vy * ny) + vz * nz;
    const V fn = LaneIsa::max(kn * delta - etan * vn, zero);
    const V tx = vx - vn * nx, ty = vy - vn * ny, tz = vz - vn * nz;
    const V fmax = mu * fn;
    // Eq. (8): rotate delta_t from n_prev onto n (rotate_between), new contacts from n.
    const M fresh = LaneIsa::ne(gv[3], zero);
    const V px = sel(fresh, nx, gh0[3]), py = sel(fresh, ny, gh1[2]), pz = sel(fresh, nz, gh1[3]);
    const V hx = sel(fresh, zero, gh0[0]), hy = sel(fresh, zero, gh0[1]),
            hz = sel(fresh, zero, gh0[2]);
    const V kx = py * nz - pz * ny, ky = pz * nx - px * nz, kz = px * ny - py * nx;
    const V c = (px * nx + py * ny) + pz * nz;
    const V kdv = (kx * hx + ky * hy) + kz * hz;
    const M flip = LaneIsa::le(c, bc(-1.0 + 1e-12));
    // The lanes a select discards must not raise FP exceptions (the tests trap them):
    // their divisors are replaced by 1.
    const V one = bc(1.0);
    const V qf = kdv / sel(flip, one, one + c);
    V ddx = (c * hx + (ky * hz - kz * hy)) + kx * qf;
    V ddy = (c * hy + (kz * hx - kx * hz)) + ky * qf;
    V ddz = (c * hz + (kx * hy - ky * hx)) + kz * qf;
    ddx = sel(flip, zero - hx, ddx);
    ddy = sel(flip, zero - hy, ddy);
    ddz = sel(flip, zero - hz, ddz);
    // Strip the normal component, integrate v_t.
    const V dn = (ddx * nx + ddy * ny) + ddz * nz;
    const V vdt = bc(dt);
    ddx = (ddx - dn * nx) + tx * vdt;
    ddy = (ddy - dn * ny) + ty * vdt;
    ddz = (ddz - dn * nz) + tz * vdt;
    // Eq. (6)-(8): spring-dashpot, Coulomb-saturated along u_t,cumul.
    const V mkt = zero - kt;
    V ftx = mkt * ddx - etat * tx, fty = mkt * ddy - etat * ty, ftz = mkt * ddz - etat * tz;
    const V ft2 = (ftx * ftx + fty * fty) + ftz * ftz;
    const M sat = LaneIsa::gt(ft2, fmax * fmax);
    // Six of the law's ten divisions and a sqrt, only for a queue with a sliding lane
    // (~5 % of the contacts slide; the divider is the busiest unit of this loop).
    if (LaneIsa::any(sat)) {
      const V s = sel(sat, LaneIsa::sqrt(ft2), one);
      const V kts = sel(sat, kt, one);
      const V ux = ftx / s, uy = fty / s, uz = ftz / s;
      const V mf = zero - fmax;
      ddx = sel(sat, (mf * ux - etat * tx) / kts, ddx);
      ddy = sel(sat, (mf * uy - etat * ty) / kts, ddy);
      ddz = sel(sat, (mf * uz - etat * tz) / kts, ddz);
      ftx = sel(sat, fmax * ux, ftx);
      fty = sel(sat, fmax * uy, fty);
      ftz = sel(sat, fmax * uz, ftz);
    }
    const V fx = fn * nx + ftx, fy = fn * ny + fty, fz = fn * nz + ftz;
    const V gx = ny * fz - nz * fy, gy = nz * fx - nx * fz, gz = nx * fy - ny * fx;

    // Back to rows: the history row (delta_t, n_prev) as two overlapping 4-double
    // stores (ddz and nx written twice, the same values), the output row (f, n x f,
    // delta/2) likewise.
    __m256d ha[L], hb[L], oa[L], ob[L];
    lanes_to_rows(ddx, ddy, ddz, nx, ha);
    lanes_to_rows(ddz, nx, ny, nz, hb);
    lanes_to_rows(fx, fy, fz, gx, oa);
    lanes_to_rows(gx, gy, gz, hd, ob);
    for (int j = 0; j < used; ++j) {
      double* h = hist[row[j]].delta_t.data();
      _mm256_storeu_pd(h, ha[j]);
      _mm256_storeu_pd(h + 2, hb[j]);
      double* o = out[row[j]].f.data();
      _mm256_storeu_pd(o, oa[j]);
      _mm256_storeu_pd(o + 3, ob[j]);
    }
  }
};

#endif  // TANGLE_SPHERE_LANES

}  // namespace

template <bool Memory, bool Rolling>
void System::sphere_forces(bool kick) {
  const double dt = params.dt;
  const std::size_t nt = types.size(), nw = walls.size();
  const std::size_t np = contacts.pairs.size(), nwc = contacts.walls.size();
  const std::size_t n = store.size();
  const Vec3* x = store.x.data();
  const Vec3* v = store.v.data();
  const Vec3* w = store.w.data();
  const std::uint16_t* type = store.type.data();
  // Every particle is one sphere at its centre of mass: its radius is the bounding
  // radius cached at the rebuild.
  const double* rad = radius_.data();
  const PairContact* pairs = contacts.pairs.data();
  std::uint8_t* active = contacts.pair_active.data();
  const ContactCoeffs* pp = pp_coeffs_.data();
  const double* pp_reff = pp_reff_.data();
  ContactSet& cs = contacts;
  const KickCoeffs* kc = kick_coeffs();
  const SphereOutput* sout = cs.sphere_out.data();
  const SphereOutput zero_out{Vec3::Zero(), Vec3::Zero(), 0.0};  // a lean row not touching
  // Rolling friction needs the full rows (m_k, and a torque that is not -s n x f).
  using History = std::conditional_t<Rolling, ContactHistory, TangentialHistory>;
  History* hist;
  if constexpr (Rolling)
    hist = cs.pair_hist.data();
  else
    hist = cs.sphere_hist.data();

  // The pair loop's rows split over the threads by their cost (cost_split), in granules of
  // kGranule rows: a row costs 1, and kTouchCost more if it touched at the last force
  // evaluation (the law, its history and its output). An equal count of rows gave a
  // thread up to 1.4 times the mean cost as a falling lattice landed (its bottom rows
  // touching, its top ones not), and 1.01-1.08 at 4-16 threads in the packing after
  // (probe sphsplit, bench/RESULTS.md session 15).
  constexpr std::size_t kGranule = 64;
  constexpr std::uint64_t kTouchCost = 6;
  const std::size_t n_granules = (np + kGranule - 1) / kGranule;
  if (n >= kMinParallel) prepare_split(n_granules);
  auto row_split = [&]() -> std::pair<std::size_t, std::size_t> {
    const auto [g0, g1] = cost_split(n_granules, [&](std::size_t g) {
      const std::size_t k0 = g * kGranule, k1 = std::min(np, k0 + kGranule);
      std::uint64_t touching = 0;
      for (std::size_t k = k0; k < k1; ++k) touching += active[k];
      return static_cast<std::uint64_t>(k1 - k0) + kTouchCost * touching;
    });
    return {std::min(np, g0 * kGranule), std::min(np, g1 * kGranule)};
  };

#pragma omp parallel if (n >= kMinParallel)
  {
    const auto [k_begin, k_end] = row_split();
#if TANGLE_SPHERE_LANES
    if constexpr (Memory && !Rolling) {
      constexpr int L = SphereLanes::L;
      // The law on L touching rows at once (SphereLanes above): the distance test is
      // scalar, per row; the rows that touch are staged in a queue, and each
      // full queue of L is evaluated lane-wise (8 lanes of AVX-512 measured faster than
      // 4 of AVX2 on the EPYC: the law is a long chain of sqrt and divisions). Every
      // lane runs the same instructions (a partial queue is padded with copies of its
      // first row), so a row's bits do not depend on its lane, its queue or the thread
      // count.
      // One type (the usual case): the radius and the coefficients are the same for
      // every row, broadcast into the lanes (2 of the 8 per-row group stores fewer).
      auto rows = [&](auto uniform) {
        constexpr bool Uniform = decltype(uniform)::value;
        SphereLanes q;
        if constexpr (Uniform) q.uniform(n > 0 ? rad[0] : 0.0, pp[0]);
        int cnt = 0;
        for (std::size_t k = k_begin; k < k_end; ++k) {
          const PairContact& pc = pairs[k];
          const std::uint32_t a = pc.a, b = pc.b;
          double ra, rb;
          if constexpr (Uniform) {
            ra = rb = q.uni[0];
          } else {
            ra = rad[a];
            rb = rad[b];
          }
          const Vec3 d = x[a] - x[b];
          const double rsum = ra + rb;
          const double dist2 = d.squaredNorm();
          // The rows that touched at the rebuild come first in each block of
          // ContactSet::kTouchBlock, so this branch is predicted: a row that does not
          // touch costs its distance test only.
          const bool touching = (dist2 < rsum * rsum) & (dist2 != 0.0);
          if (!touching) {
            if (active[k]) {  // the contact ended: a zero row for the gather
              cs.sphere_out[k] = zero_out;
              active[k] = 0;
            }
            continue;
          }
          const std::size_t ci = Uniform ? 0 : static_cast<std::size_t>(type[a]) * nt + type[b];
          q.template load<Uniform>(cnt, static_cast<std::uint32_t>(k), d, dist2, ra, rb,
                                   v[a].data(), v[b].data(), w[a].data(), w[b].data(), hist[k],
                                   active[k] != 0, pp[ci]);
          active[k] = 1;
          ++cnt;
          if (cnt == L) {
            q.template eval<Uniform>(dt, hist, cs.sphere_out.data(), L);
            cnt = 0;
          }
        }
        if (cnt > 0) {
          for (int j = cnt; j < L; ++j) q.copy_lane(j, 0);
          q.template eval<Uniform>(dt, hist, cs.sphere_out.data(), cnt);
        }
      };
      if (nt == 1)
        rows(std::true_type{});
      else
        rows(std::false_type{});
    } else
#endif
    {
      for (std::size_t k = k_begin; k < k_end; ++k) {
        const PairContact& pc = pairs[k];
        const std::uint32_t a = pc.a, b = pc.b;
        const double ra = rad[a], rb = rad[b];
        const Vec3 d = x[a] - x[b];
        const double rsum = ra + rb;
        const double dist2 = d.squaredNorm();
        if (dist2 >= rsum * rsum || dist2 == 0.0) {
          if constexpr (Rolling)
            cs.pair_slot[k] = ContactSet::kZeroSlot;
          else if (active[k])
            cs.sphere_out[k] = zero_out;  // a zero row for the gather
          active[k] = 0;
          continue;
        }
        const double dist = std::sqrt(dist2);
        const Vec3 nrm = d / dist;
        const double delta = rsum - dist;
        // Contact point: midpoint of the surface points ca - ra n and cb + rb n, so the
        // lever arms are -sa n and sb n (the sphere centres are the centres of mass).
        const double half_delta = 0.5 * delta;
        const double sa = ra - half_delta, sb = rb - half_delta;
        const Vec3 v_rel = (v[a] - v[b]) - (sa * w[a] + sb * w[b]).cross(nrm);
        const Vec3 w_rel = w[a] - w[b];
        History& h = hist[k];
        if (!active[k]) {
          h = History{};
          h.n_prev = nrm;
          active[k] = 1;
        }
        const std::size_t ci = static_cast<std::size_t>(type[a]) * nt + type[b];
        const ContactForceOut fo =
            contact_force<Memory, Rolling>(pp[ci], nrm, delta, v_rel, w_rel, pp_reff[ci], dt, h);
        const Vec3 nxf = nrm.cross(fo.force);
        if constexpr (Rolling) {
          cs.pair_slot[k] = static_cast<std::uint32_t>(k + 1);  // one slot per row here
          ContactOutput& out = cs.pair_out[k + 1];
          out.f = fo.force;
          out.ta = fo.torque - sa * nxf;
          out.tb = -sb * nxf - fo.torque;
        } else {
          SphereOutput& out = cs.sphere_out[k];
          out.f = fo.force;
          out.nxf = nxf;
          out.half_delta = half_delta;
        }
      }
    }

#pragma omp for schedule(static)
    for (std::size_t k = 0; k < nwc; ++k) {
      const WallContact& wc = cs.walls[k];
      const Wall& wall = walls[wc.wall];
      const std::uint32_t i = wc.i;
      const double r = rad[i];
      const Vec3 c = x[i];
      ContactOutput& out = cs.wall_out[k];
      WallProximity pr{Vec3::UnitZ(), r};
      if (wall.active) pr = wall_proximity(wall, c);
      const double delta = r - pr.distance;
      if (!wall.active || delta <= 0.0) {
        cs.wall_active[k] = 0;
        continue;
      }
      const Vec3 nrm = pr.normal;
      const Vec3 pt = c - (r - 0.5 * delta) * nrm;
      const Vec3 li = pt - x[i];
      const Vec3 v_rel = v[i] + w[i].cross(li) - wall.velocity;
      ContactHistory& h = cs.wall_hist[k];
      if (!cs.wall_active[k]) {
        h = ContactHistory{Vec3::Zero(), nrm, Vec3::Zero()};
        cs.wall_active[k] = 1;
      }
      const ContactForceOut fo = contact_force<Memory, Rolling>(
          pw_coeffs_[static_cast<std::size_t>(type[i]) * nw + wc.wall], nrm, delta, v_rel, w[i],
          r, dt, h);
      out.f = fo.force;
      out.ta = li.cross(fo.force) + fo.torque;
    }

    // Deterministic accumulation: each particle gathers its contacts in id order.
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 fsum = Vec3::Zero(), tsum = Vec3::Zero();
      const double ri = rad[i];
#if TANGLE_SPHERE_LANES
      if constexpr (!Rolling) {
        // The lean gather below in 4-wide registers: (f, nxf.x) and (nxf, delta/2) of a
        // row are each four contiguous doubles, the fourth lane unused. Every used lane
        // does the scalar loop's operations in its order: the same bits. The list comes
        // in whole blocks (padded with the zero row), so the inner loop is unrolled.
        __m256d f4 = _mm256_setzero_pd(), t4 = _mm256_setzero_pd();
        const __m256d vri = _mm256_set1_pd(ri);
        constexpr std::uint32_t B = ContactSet::kIncidenceBlock;
        for (std::uint32_t r0 = cs.inc_start[i]; r0 < cs.inc_start[i + 1]; r0 += B) {
          for (std::uint32_t r = r0; r < r0 + B; ++r) {
            const std::uint32_t code = cs.inc[r];
            const SphereOutput& o = sout[code >> 1];
            // Side b adds -f: the sign bit flipped, exactly (-1) f.
            const __m256d side = _mm256_castsi256_pd(
                _mm256_set1_epi64x(static_cast<long long>(code & 1u) << 63));
            const __m256d of = _mm256_loadu_pd(o.f.data());
            const __m256d on = _mm256_loadu_pd(o.nxf.data());  // n x f, delta/2
            const __m256d sc = _mm256_permute4x64_pd(on, 0xFF) - vri;
            f4 = f4 + _mm256_xor_pd(side, of);
            t4 = t4 + sc * on;
          }
        }
        alignas(32) double fb[4], tb[4];
        _mm256_store_pd(fb, f4);
        _mm256_store_pd(tb, t4);
        fsum = Vec3(fb[0], fb[1], fb[2]);
        tsum = Vec3(tb[0], tb[1], tb[2]);
      } else
#endif
      if constexpr (Rolling) {
        cs.add_pair_outputs(i, fsum, tsum);  // full rows: only touching contacts have one
      } else {
        for (std::uint32_t r = cs.inc_start[i]; r < cs.inc_start[i + 1]; ++r) {
          // Without a branch: touching or not, and side a or b, are both close to a
          // coin toss per incidence (42 % of the rows do not touch), and mispredicted
          // branches cost more than the arithmetic. A row not touching is a zero row
          // (the pair loop zeroes it when its contact ends; the padding reads the one
          // at np), and adding zeros leaves the sums' bits as they are; side b adds
          // (-1) f, which is exactly fsum - f. The torque -s (n x f) with
          // s = r - delta/2 is written (delta/2 - r) (n x f): the same bits.
          const std::uint32_t code = cs.inc[r];
          const SphereOutput& o = sout[code >> 1];
          const double side = 1.0 - 2.0 * static_cast<double>(code & 1u);
          fsum += side * o.f;
          tsum += (o.half_delta - ri) * o.nxf;
        }
      }
      cs.add_wall_outputs(i, fsum, tsum);
      const KickCoeffs& c = kc[type[i]];
      const Vec3 f = fsum + c.weight;
      store.f[i] = f;
      store.t[i] = tsum;
      if (kick) {
        tangle::kick(store.v[i], f, c.inv_m, dt);
        // rotate_kick of an isotropic body, written out so that it is inlined.
        if (c.isotropic)
          store.w[i] += c.kick_w * tsum;
        else
          rotate_kick(store.q[i], store.w[i], tsum, types[type[i]].inertia, dt, false);
      }
    }
  }
}

// The first half step of a spheres-only system: v += dt/2 f/m, x += dt v, the half kick
// of omega and the exact drift of q (kernels/rigid_body.hpp), and the largest squared
// displacement since the last rebuild. Eight spheres at a time where all types are
// isotropic; the scalar loop (the same formulas, in the same order: the same bits)
// takes the tail, and any body whose rotor needs the trigonometric branch.
double System::sphere_kick_drift() {
  const double dt = params.dt;
  const std::size_t n = store.size();
  const KickCoeffs* kc = kick_coeffs();
  const std::size_t nt = types.size();
  bool isotropic = true;
  kick_v_.resize(nt);
  for (std::size_t k = 0; k < nt; ++k) {
    isotropic = isotropic && kc[k].isotropic;
    kick_v_[k] = 0.5 * dt * kc[k].inv_m;  // kick_drift's coefficient, the same bits
  }
  const double* kv = kick_v_.data();
  const std::uint16_t* type = store.type.data();
  double* xs = store.x.data()->data();
  double* vs = store.v.data()->data();
  double* ws = store.w.data()->data();
  const double* fs = store.f.data()->data();
  const double* ts = store.t.data()->data();
  const double* xr = store.x_ref.data()->data();
  double* qs = store.q.data()->coeffs().data();
  static_assert(sizeof(Vec3) == 3 * sizeof(double) && sizeof(Quat) == 4 * sizeof(double));
  const double hdt2 = 0.25 * dt * dt, half_dt = 0.5 * dt;

  auto scalar = [&](std::size_t i) {
    const KickCoeffs& c = kc[type[i]];
    kick_drift(store.x[i], store.v[i], store.f[i], c.inv_m, dt);
    if (c.isotropic)
      rotate_kick_drift_isotropic(store.q[i], store.w[i], store.t[i], c.kick_w, dt);
    else
      rotate_kick_drift(store.q[i], store.w[i], store.t[i], types[type[i]].inertia, dt, false);
    const Vec3 d = store.x[i] - store.x_ref[i];
    return squared_norm(d.x(), d.y(), d.z());
  };

  const std::size_t nb = isotropic ? n / 8 : 0;  // blocks of eight
  double max_d2 = 0.0;
#pragma omp parallel reduction(max : max_d2) if (n >= kMinParallel)
  {
    V8 vmax = {};
#pragma omp for schedule(static) nowait
    for (std::size_t b = 0; b < nb; ++b) {
      const std::size_t i = 8 * b, o = 24 * b;
      alignas(64) double cv[8], cw[8];
      for (int p = 0; p < 8; ++p) {
        cv[p] = kv[type[i + p]];
        cw[p] = kc[type[i + p]].kick_w;
      }
      V8 c0, c1, c2;
      spread3(load8(cv), c0, c1, c2);
      // Translation, element-wise: v += (dt/2 / m) f; x += dt v.
      V8 v0 = load8(vs + o) + c0 * load8(fs + o);
      V8 v1 = load8(vs + o + 8) + c1 * load8(fs + o + 8);
      V8 v2 = load8(vs + o + 16) + c2 * load8(fs + o + 16);
      const V8 x0 = load8(xs + o) + dt * v0;
      const V8 x1 = load8(xs + o + 8) + dt * v1;
      const V8 x2 = load8(xs + o + 16) + dt * v2;
      store8(vs + o, v0); store8(vs + o + 8, v1); store8(vs + o + 16, v2);
      store8(xs + o, x0); store8(xs + o + 8, x1); store8(xs + o + 16, x2);
      {
        V8 dx, dy, dz;
        split3(x0 - load8(xr + o), x1 - load8(xr + o + 8), x2 - load8(xr + o + 16), dx, dy, dz);
        const V8 d2 = squared_norm(dx, dy, dz);
        vmax = d2 > vmax ? d2 : vmax;
      }
      // omega += (dt/2 / I) t, element-wise; then the rotor on components.
      spread3(load8(cw), c0, c1, c2);
      const V8 w0 = load8(ws + o) + c0 * load8(ts + o);
      const V8 w1 = load8(ws + o + 8) + c1 * load8(ts + o + 8);
      const V8 w2 = load8(ws + o + 16) + c2 * load8(ts + o + 16);
      store8(ws + o, w0); store8(ws + o + 8, w1); store8(ws + o + 16, w2);
      V8 wx, wy, wz;
      split3(w0, w1, w2, wx, wy, wz);
      const V8 h2 = hdt2 * squared_norm(wx, wy, wz);
      bool series = true;
      for (int p = 0; p < 8; ++p) series = series && h2[p] < 1e-6;
      if (!series) {  // a fast spinner in the block: each body by the scalar drift
        for (int p = 0; p < 8; ++p) rotate_drift_isotropic(store.q[i + p], store.w[i + p], dt);
        continue;
      }
      V8 ch, s;
      isotropic_series(h2, half_dt, ch, s);
      double* qb = qs + 32 * b;
      V8 q[4] = {load8(qb), load8(qb + 8), load8(qb + 16), load8(qb + 24)};
      V8 qx, qy, qz, qw;
      split4(q, qx, qy, qz, qw);
      isotropic_rotate(qx, qy, qz, qw, wx, wy, wz, ch, s);
      join4(qx, qy, qz, qw, q);
      for (int k = 0; k < 4; ++k) store8(qb + 8 * k, q[k]);
    }
    for (int p = 0; p < 8; ++p) max_d2 = std::max(max_d2, vmax[p]);
#pragma omp for schedule(static)
    for (std::size_t i = 8 * nb; i < n; ++i) max_d2 = std::max(max_d2, scalar(i));
  }
  return max_d2;
}

// The kick coefficients per type: 1 / m and 0.5 dt / I, the values the kernels would
// compute per body (the same bits), once per step instead of two divisions per body.
const System::KickCoeffs* System::kick_coeffs() {
  kick_.resize(types.size());
  for (std::size_t k = 0; k < types.size(); ++k) {
    const ParticleType& t = types[k];
    kick_[k] = KickCoeffs{1.0 / t.mass, 0.5 * params.dt / t.inertia[0], t.mass * params.gravity,
                          t.isotropic};
  }
  return kick_.data();
}

template void System::sphere_forces<false, false>(bool);
template void System::sphere_forces<false, true>(bool);
template void System::sphere_forces<true, false>(bool);
template void System::sphere_forces<true, true>(bool);

}  // namespace tangle
