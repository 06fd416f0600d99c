# rig-worker: the MPI Communicator, lease client, predict and train runners.
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(spdlog REQUIRED)

# autorig_mpi: core/train/communicator.h over MPI, for rig-worker, rig-train and the tests.
add_library(autorig_mpi mpi_communicator.cpp)
add_library(autorig::mpi ALIAS autorig_mpi)
target_include_directories(autorig_mpi PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_mpi PUBLIC autorig::core MPI::MPI_CXX PRIVATE autorig::warnings)

include(train.cmake)
