// SPDX-License-Identifier: GPL-3.0-or-later
#include "icestab/campaign/frozen_format.hpp"

#include <cstdint>
#include <utility>

#include "binary.hpp"

namespace icestab {

using binary::Get;
using binary::Put;

namespace {
constexpr std::size_t kRecordBytes = 48;  // without the eigenvalues
constexpr std::size_t kEigenvalueBytes = 8;
}  // namespace

void EncodeFrozen(const std::vector<FrozenRecord>& frozen, FrozenRecording mode,
                  std::string* out) {
  if (mode == FrozenRecording::kNone) return;
  const bool eig = mode == FrozenRecording::kAll;
  out->reserve(frozen.size() * (eig ? 152 : kRecordBytes));
  for (const FrozenRecord& r : frozen) {
    const LoopDesign& d = r.design;
    Put<double>(out, r.t);
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(r.loop));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(d.care_status));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(d.care_path));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(eig ? d.eig_plant.size() : 0));
    Put<std::uint8_t>(out, static_cast<std::uint8_t>(eig ? d.eig_closed.size() : 0));
    Put<std::uint8_t>(out, 0);
    Put<std::uint16_t>(out, 0);
    Put<double>(out, d.lambda);
    Put<double>(out, d.closed_abscissa);
    Put<double>(out, d.certificate_margin);
    Put<double>(out, d.care_residual);
    if (!eig) continue;
    for (const LoopEigenvalues* e : {&d.eig_plant, &d.eig_closed}) {
      for (int i = 0; i < e->size(); ++i) {
        Put<float>(out, static_cast<float>((*e)[i].real()));
        Put<float>(out, static_cast<float>((*e)[i].imag()));
      }
    }
  }
}

std::vector<FrozenEntry> DecodeFrozen(const std::string& blob) {
  std::vector<FrozenEntry> out;
  std::size_t p = 0;
  while (p + kRecordBytes <= blob.size()) {
    FrozenEntry e;
    const char* b = blob.data() + p;
    e.t = Get<double>(b);
    e.loop = Get<std::uint8_t>(b + 8);
    e.care_status = Get<std::uint8_t>(b + 9);
    e.care_path = Get<std::uint8_t>(b + 10);
    const int n_plant = Get<std::uint8_t>(b + 11);
    const int n_closed = Get<std::uint8_t>(b + 12);
    e.lambda = Get<double>(b + 16);
    e.closed_abscissa = Get<double>(b + 24);
    e.certificate_margin = Get<double>(b + 32);
    e.care_residual = Get<double>(b + 40);
    if (p + kRecordBytes + (n_plant + n_closed) * kEigenvalueBytes > blob.size()) break;
    p += kRecordBytes;
    for (auto [n, v] : {std::pair{n_plant, &e.eig_plant}, std::pair{n_closed, &e.eig_closed}}) {
      for (int i = 0; i < n; ++i, p += kEigenvalueBytes) {
        v->emplace_back(Get<float>(blob.data() + p), Get<float>(blob.data() + p + 4));
      }
    }
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace icestab
