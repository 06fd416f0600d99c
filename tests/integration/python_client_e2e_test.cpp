// The Python client (client/python, package autorig) against the real rig-server and
// workers: tests/client/python_client_check.py predicts from a file, from arrays and from a
// .gltf with an external .bin, checks errors, trains a small job, watches it to the end and
// downloads its checkpoint.
#include "tests/integration/live_service.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;

TEST(PythonClientE2E, PredictTrainWatchDownload) {
  LiveService service(LiveServiceOptions{.ranks = 1, .server_flags = {}, .tokens = {}, .name = "python"});
  service.start();
  const std::string mesh = character_file(service.data_dir());
  const fs::path gltf = fs::path(AUTORIG_SHARED_DATA_DIR) / "kaykit-manny" / "manny_med_mod.gltf";
  ASSERT_TRUE(fs::exists(gltf)) << gltf;
  ::setenv("PYTHONPATH", AUTORIG_PYTHON_DIR, 1);
  std::string out;
  const int code = run_command({"/usr/bin/python3", AUTORIG_PYTHON_CHECK, service.address(), mesh, gltf.string()},
                               &out, 900);
  EXPECT_EQ(code, 0) << out << "\n" << service.logs_tail();
  EXPECT_NE(out.find("python client: ok"), std::string::npos) << out;
}

}  // namespace
}  // namespace autorig::itest
