// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Small dense kernels behind the Riccati solver (docs/riccati.md): reordering a real
/// Schur form (Bai–Demmel direct swaps, as LAPACK dtrexc/dlaexc) and the Bartels–Stewart
/// solve of a Lyapunov equation with a quasi-triangular coefficient.
/// Every function here works in place on bounded-size Eigen types and allocates nothing;
/// all are thread-safe on distinct arguments (no shared state).

#include <cmath>
#include <complex>
#include <memory>
#include <span>

#include <Eigen/Core>

namespace icestab {

/// Largest order of a Hamiltonian handled by the kernels (2·kMaxCareStates).
inline constexpr int kMaxSchurOrder = 32;
/// Largest order of a Lyapunov equation handled by the kernels (kMaxCareStates).
inline constexpr int kMaxLyapunovOrder = 16;

using SchurMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxSchurOrder, kMaxSchurOrder>;
using LyapunovMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLyapunovOrder, kMaxLyapunovOrder>;

/// Real Schur decomposition A = Z·T·Z' in place (T ← Z'AZ, Z orthogonal): Hessenberg
/// reduction by Householder reflections, then the Francis double-shift QR iteration with
/// Wilkinson's and MATLAB's exceptional shifts — the algorithm of Eigen's RealSchur (EISPACK
/// hqr2), rewritten with scalar loops because Eigen's block expressions dominate its run time
/// at these sizes. Real eigenvalue pairs are split (a 2×2 block always holds a complex pair);
/// every entry below the blocks is exactly zero.
/// @param T in: A (N×N); out: T.  @param Z out: Z if want_z (resized), untouched otherwise.
/// @param shift_hints approximate eigenvalues of A (any number, any order, conjugates
///   optional; e.g. those of a nearby matrix): the first double-shift sweep on each new
///   active window uses the hint nearest the trailing 2×2 block's eigenvalue instead of the
///   Francis shift. Close hints save sweeps; the result is a backward-stable Schur form
///   whatever they are (its rounding, not its guarantees, depends on them). Empty: the plain
///   algorithm.
/// @returns false if the QR iteration needed more than 40·N iterations.
bool RealSchurInPlace(SchurMatrix& T, SchurMatrix& Z, bool want_z,
                      std::span<const std::complex<double>> shift_hints = {});
bool RealSchurInPlace(LyapunovMatrix& T, LyapunovMatrix& Z, bool want_z,
                      std::span<const std::complex<double>> shift_hints = {});

/// Swaps the adjacent diagonal blocks T11 (n1×n1, starting at row/column j) and T22 (n2×n2,
/// starting at j + n1) of the upper quasi-triangular T (N×N real Schur form, 2×2 blocks hold
/// complex pairs and have a nonzero subdiagonal, every other subdiagonal entry is exactly 0),
/// by an orthogonal similarity T ← Z'TZ that is accumulated into U ← UZ.
/// n1 = n2 = 1 uses one Givens rotation; otherwise Z comes from a QR factorisation of
/// [−X; I] with T11·X − X·T22 = T12 (Bai & Demmel 1993), as in LAPACK dlaexc.
/// @returns false, leaving T and U unchanged, when the swap fails the weak or strong
/// stability test of Bai & Demmel (max|lower-left block of Z'DZ| or max|D − Z·D̃·Z'| above
/// 100·eps·max|D|, D the k×k diagonal part being swapped, D̃ the swapped one): the two
/// blocks have eigenvalues too close to be separated in double precision.
bool SwapSchurBlocks(SchurMatrix& T, SchurMatrix& U, int j, int n1, int n2);

/// Reorders the real Schur form U'HU = T so that every eigenvalue with negative real part
/// comes first (relative order of the stable and of the unstable blocks kept), updating U.
/// @returns the number of leading eigenvalues with Re λ < 0, or −1 if a swap was rejected
/// (T and U then hold the partially reordered, still valid, Schur form).
int ReorderSchurStableFirst(SchurMatrix& T, SchurMatrix& U);

/// Eigenvalues of a real quasi-triangular T, in diagonal order (a complex pair from a 2×2
/// block, positive imaginary part first). `out` must have T.rows() entries.
template <typename Matrix, typename Vector>
void QuasiTriangularEigenvalues(const Matrix& T, Vector& out) {
  const int N = static_cast<int>(T.rows());
  for (int i = 0; i < N;) {
    if (i + 1 < N && T(i + 1, i) != 0.0) {
      const double a = T(i, i), b = T(i, i + 1), c = T(i + 1, i), d = T(i + 1, i + 1);
      const double p = 0.5 * (a - d);
      const double disc = p * p + b * c;
      const double re = 0.5 * (a + d);
      const double im = disc < 0.0 ? std::sqrt(-disc) : 0.0;
      out[i] = std::complex<double>(re, im);
      out[i + 1] = std::complex<double>(re, -im);
      i += 2;
    } else {
      out[i] = std::complex<double>(T(i, i), 0.0);
      i += 1;
    }
  }
}

/// Solves T'Y + YT = C for symmetric Y (Bartels–Stewart back substitution), where T is n×n
/// upper quasi-triangular (a real Schur form as above) and C n×n symmetric; Y overwrites C.
/// Each 1×1/2×2 block equation is solved through its Kronecker form with complete
/// pivoting; a block whose eigenvalue sum λi + λj is below `eps·‖T‖` in modulus is
/// perturbed to that size (LAPACK's dlasy2 habit) — callers make sure T is stable, so this
/// only guards against division by zero.
/// @pre n ≤ kMaxLyapunovOrder.
void SolveQuasiTriangularLyapunov(const LyapunovMatrix& T, LyapunovMatrix& C);

/// The block factorisations of SolveQuasiTriangularLyapunov for one T (the complete-pivoting
/// eliminations of its 2×2-block equations), so that further right-hand sides with the same
/// T skip them (the chord steps of the CARE solver). Its storage (~40 kB, for n = 16) is
/// allocated once, by the constructor; the solves allocate nothing.
class LyapunovFactors {
 public:
  LyapunovFactors();
  ~LyapunovFactors();
  LyapunovFactors(LyapunovFactors&&) noexcept;
  LyapunovFactors& operator=(LyapunovFactors&&) noexcept;

 private:
  struct Pairs;
  std::unique_ptr<Pairs> pairs_;
  friend void SolveQuasiTriangularLyapunov(const LyapunovMatrix&, LyapunovMatrix&,
                                           LyapunovFactors&);
  friend void SolveQuasiTriangularLyapunovAgain(const LyapunovMatrix&, const LyapunovFactors&,
                                                LyapunovMatrix&);
};

/// SolveQuasiTriangularLyapunov that also records T's block factorisations in `factors`.
void SolveQuasiTriangularLyapunov(const LyapunovMatrix& T, LyapunovMatrix& C,
                                  LyapunovFactors& factors);
/// The same solve for another C with the factorisations recorded for this T by the call
/// above: the same operations on C, so the same bytes as SolveQuasiTriangularLyapunov(T, C).
/// @pre `factors` were recorded for this T (same entries) and not for another since.
void SolveQuasiTriangularLyapunovAgain(const LyapunovMatrix& T, const LyapunovFactors& factors,
                                       LyapunovMatrix& C);

}  // namespace icestab
