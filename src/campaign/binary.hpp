// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
// Native-endian (little-endian on every supported machine) fixed-size values in byte strings:
// the journal's and frozen.bin's encodings. Private to the campaign library.

#include <cstring>
#include <string>

namespace icestab::binary {

template <typename T>
void Put(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof v);
}

template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace icestab::binary
