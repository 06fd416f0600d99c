# rig-worker: the MPI Communicator, lease client, predict and train runners.
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(spdlog REQUIRED)

# autorig_mpi: core/train/communicator.h over MPI, for rig-worker, rig-train and the tests.
add_library(autorig_mpi mpi_communicator.cpp)
add_library(autorig::mpi ALIAS autorig_mpi)
target_include_directories(autorig_mpi PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_mpi PUBLIC autorig::core MPI::MPI_CXX PRIVATE autorig::warnings)

# autorig_worker: everything of rig-worker but main(), without MPI (it talks to peers
# through train::Communicator), so the unit tests link it with a fake.
add_library(autorig_worker
  command.cpp
  batch_shares.cpp
  predict_response.cpp
  predict_runner.cpp
  model_cache.cpp
  server_link.cpp
  complete_split.cpp
  artifact_client.cpp
  lease_monitor.cpp
  job_observer.cpp
  train_job.cpp
  train_runner.cpp
  batch_predict_job.cpp
  worker_loop.cpp
  worker_options.cpp)
add_library(autorig::worker ALIAS autorig_worker)
target_include_directories(autorig_worker PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_worker
  PUBLIC autorig::core autorig::proto autorig::predict_layout spdlog::spdlog
  PRIVATE autorig::warnings)

add_executable(rig-worker rig_worker.cpp)
target_link_libraries(rig-worker PRIVATE autorig::worker autorig::mpi autorig::sandbox autorig::warnings)
autorig_needs_rig_import(rig-worker)
target_compile_definitions(rig-worker PRIVATE
  AUTORIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" AUTORIG_VERSION="${PROJECT_VERSION}")
include(train.cmake)
