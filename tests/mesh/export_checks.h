// Helpers the export tests share: the dense weights a k-slot export must give back, and a
// shell command's status and output (the Khronos validator, headless Blender).
#pragma once

#include "core/mesh/asset.h"
#include "core/mesh/skin_influences.h"
#include "core/rig/standard_rig.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>
#include <utility>

namespace autorig::mesh::export_checks {

// Dense 22 × V weights that a 4-slot export of `r.skin` over `a`'s vertices must give back.
inline MatrixXf top4(const rig::StandardRig& r, const RiggedAsset& a) {
  auto inf = top_influences(r.skin, 4, a.vertices, r.joints);
  EXPECT_TRUE(inf.ok()) << inf.status();
  MatrixXf dense = MatrixXf::Zero(rig::kNumJoints, a.vertex_count());
  if (!inf.ok()) return dense;
  for (std::int64_t v = 0; v < a.vertex_count(); ++v)
    for (int s = 0; s < 4; ++s) dense(inf->joint(v, s), v) += inf->weight(v, s);
  return dense;
}

// Runs a shell command; returns (exit status, combined stdout and stderr).
inline std::pair<int, std::string> run_shell(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return {-1, "popen failed"};
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), p) != nullptr) out += buf.data();
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace autorig::mesh::export_checks
