# End-to-end tests (issue 4 §5): the real rig-server on 127.0.0.1:0 with a temporary data
# directory and `mpirun -np 2 rig-worker`, started and torn down by tests/integration/
# live_service.h; rigctl's exit statuses; a real Prometheus scraping /metrics.  Label
# integration (minutes, not seconds: training jobs, killed ranks, a restarted server).
set(autorig_itest_binaries)
foreach(target rig-server rig-worker rigctl)
  if(TARGET ${target})
    list(APPEND autorig_itest_binaries ${target})
  endif()
endforeach()

autorig_test(service_e2e_test integration
  integration/live_service.cpp
  integration/job_events.cpp
  integration/predict_e2e_test.cpp
  integration/limits_e2e_test.cpp
  integration/serve_e2e_test.cpp
  integration/predict_by_reference_e2e_test.cpp
  integration/jobs_e2e_test.cpp
  integration/prometheus_e2e_test.cpp
  integration/batch_predict_e2e_test.cpp
  integration/rigged_asset_e2e_test.cpp
  integration/python_client_e2e_test.cpp)
target_link_libraries(service_e2e_test PRIVATE autorig::client_service autorig::proto)
# The binaries' paths; where a target is not defined (yet), where it would be built.
set(autorig_rig_server ${CMAKE_BINARY_DIR}/server/rig-server)
set(autorig_rig_worker ${CMAKE_BINARY_DIR}/worker/rig-worker)
if(TARGET rig-server)
  set(autorig_rig_server $<TARGET_FILE:rig-server>)
endif()
if(TARGET rig-worker)
  set(autorig_rig_worker $<TARGET_FILE:rig-worker>)
endif()
target_compile_definitions(service_e2e_test PRIVATE
  AUTORIG_RIG_SERVER="${autorig_rig_server}"
  AUTORIG_RIG_WORKER="${autorig_rig_worker}"
  AUTORIG_RIGCTL="$<TARGET_FILE:rigctl>"
  AUTORIG_BLENDER_INSPECT="${CMAKE_CURRENT_SOURCE_DIR}/integration/blender_inspect.py"
  AUTORIG_PYTHON_DIR="${CMAKE_BINARY_DIR}/python"
  AUTORIG_BLENDER_ADDON_ZIP="${CMAKE_BINARY_DIR}/blender/autorig_blender.zip"
  AUTORIG_BLENDER_ADDON_CHECK="${CMAKE_CURRENT_SOURCE_DIR}/integration/blender_addon_check.py"
  AUTORIG_PYTHON_CHECK="${CMAKE_CURRENT_SOURCE_DIR}/client/python_client_check.py")
# The binaries under test are built with the test.
list(APPEND autorig_itest_binaries autorig_python autorig_blender_addon)
if(autorig_itest_binaries)
  add_dependencies(service_e2e_test ${autorig_itest_binaries})
endif()

