#include "tests/server/test_dirs.h"

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace autorig::server::testing {

TempDir::TempDir() {
  std::string pattern = (std::filesystem::temp_directory_path() / "autorig-server-test-XXXXXX").string();
  if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

}  // namespace autorig::server::testing
