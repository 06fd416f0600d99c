// `rigctl predict` of a mesh over the server's max_message_bytes (1 MiB here): the Predict is
// refused by gRPC's size limit, and rigctl sends the file by reference instead (uploaded,
// rigged by a batch job, the result unpacked into the same -o / --npy outputs), then deletes
// the job and its dataset.  Before, the user got RESOURCE_EXHAUSTED "… retry later".
#include "tests/integration/live_service.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

namespace autorig::itest {
namespace {

namespace fs = std::filesystem;

TEST(PredictByReferenceE2E, AMeshOverTheMessageLimitIsRiggedThroughABatchJob) {
  LiveService service(LiveServiceOptions{
      .ranks = 2, .server_flags = {"--max-message-bytes", "1048576", "--chunk-bytes", "262144"}, .tokens = {}, .name = "byref"});
  service.start();
  const fs::path dir = fs::path(service.data_dir()).parent_path() / (fs::path(service.data_dir()).filename().string() + "-client");
  fs::create_directories(dir);
  const std::string obj = box_obj(100);
  ASSERT_GT(obj.size(), 1u << 20) << "the mesh must be over the message limit";
  std::ofstream(dir / "big.obj") << obj;

  std::string out;
  const int code = run_command({rigctl_binary(), "predict", (dir / "big.obj").string(), "-o", (dir / "big.glb").string(),
                                "--npy", (dir / "npy").string(), "--server", service.address(), "--json"},
                               &out, 300);
  ASSERT_EQ(code, 0) << out << "\n" << service.logs_tail();
  const nlohmann::json line = nlohmann::json::parse(out.substr(0, out.find('\n')), nullptr, false);
  ASSERT_TRUE(line.is_object()) << out;
  EXPECT_TRUE(line.contains("via_job")) << out;
  std::ifstream glb(dir / "big.glb", std::ios::binary);
  char magic[4] = {};
  glb.read(magic, 4);
  EXPECT_EQ(std::string(magic, 4), "glTF");
  EXPECT_TRUE(fs::exists(dir / "npy" / "transformed_vertices.npy") || fs::exists(dir / "npy" / "vertices.npy"))
      << "the competition layout";
  // The job and its dataset were deleted afterwards: nothing of it is listed.
  std::string jobs;
  ASSERT_EQ(run_command({rigctl_binary(), "jobs", "--server", service.address(), "--json"}, &jobs, 60), 0) << jobs;
  EXPECT_EQ(jobs.find(line.value("via_job", std::string("?"))), std::string::npos) << jobs;
  std::error_code ec;
  fs::remove_all(dir, ec);
}

}  // namespace
}  // namespace autorig::itest
