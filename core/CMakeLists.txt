find_package(OpenSSL REQUIRED)  # core/io/sha256.cpp

# autorig_core: the library.  No network, no MPI, no global state.
add_library(autorig_core)
add_library(autorig::core ALIAS autorig_core)
target_include_directories(autorig_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_core
  PUBLIC Eigen3::Eigen Threads::Threads nlohmann_json::nlohmann_json absl::status absl::statusor
  PRIVATE ZLIB::ZLIB OpenSSL::Crypto
  autorig::warnings)

# Each area lists its own sources (one file a job), so areas can change independently.
include(nn/layers.cmake)
include(nn/losses.cmake)
include(nn/optim.cmake)
include(models/models.cmake)
include(rig/rig.cmake)
include(io/io.cmake)
include(mesh/export.cmake)
include(mesh/sampling.cmake)
include(rig/metrics.cmake)
include(synth/synth.cmake)
include(mesh/import.cmake)
include(train/train.cmake)
include(predict/predict.cmake)
