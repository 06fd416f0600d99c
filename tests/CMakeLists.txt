find_package(GTest REQUIRED)
include(GoogleTest)

# autorig_test(NAME LABEL src...): one executable per area, its tests discovered into
# CTest with LABEL (unit | gradcheck | parity | integration | mpi).
function(autorig_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE autorig::core autorig::warnings GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    AUTORIG_FIXTURE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fixtures"
    AUTORIG_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  set(serial)
  if(label STREQUAL "integration" OR label STREQUAL "mpi")
    set(serial RUN_SERIAL TRUE)  # they start processes sized to all the cores
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} ${serial} DISCOVERY_TIMEOUT 120)
endfunction()

include(nn/tests.cmake)
include(nn/losses_tests.cmake)
include(nn/optim_tests.cmake)
include(models/tests.cmake)
include(rig/tests.cmake)
include(io_tests.cmake)
include(mesh/export_tests.cmake)
include(rig/metrics_tests.cmake)
include(mesh/sampling_tests.cmake)
include(synth/tests.cmake)
include(mesh/import_tests.cmake)
include(rig/name_maps_tests.cmake)
include(fuzz/fuzz.cmake)
include(train/train.cmake)
include(worker/worker.cmake)
include(predict/predict.cmake)
include(server/server.cmake)
include(client/client.cmake)
include(integration/integration.cmake)
