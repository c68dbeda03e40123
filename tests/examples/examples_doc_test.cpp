// SPDX-License-Identifier: GPL-3.0-or-later
// docs/api.md shows the example programs that tests/examples compiles and runs, verbatim.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "icestab/common/io.hpp"

namespace icestab {
namespace {

namespace fs = std::filesystem;

TEST(ApiDoc, ShowsEachCompiledExampleVerbatim) {
  const fs::path root(ICESTAB_SOURCE_DIR);
  const std::string doc = ReadFile(root / "docs" / "api.md");
  for (const char* name : {"one_flight.cpp", "one_campaign.cpp"}) {
    const std::string code = ReadFile(root / "docs" / "examples" / name);
    ASSERT_GT(code.size(), 200u) << name;
    EXPECT_NE(doc.find("```cpp\n" + code + "```"), std::string::npos)
        << "docs/api.md does not show docs/examples/" << name << " as it is";
  }
}

}  // namespace
}  // namespace icestab
