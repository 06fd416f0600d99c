# rig-server tests (issue 4 §2): the job store (reopen, crash, events without gaps,
# idempotency), the batcher, leases, auth, artifact checksums, config and mesh admission
# (unit, an injected clock, no sleeping); the in-process gRPC server on 127.0.0.1:0 with a
# fake worker playing WorkerService (integration, a few seconds).
autorig_test(server_test unit
  server/test_dirs.cpp
  server/job_store_test.cpp
  server/predict_queue_test.cpp
  server/lease_manager_test.cpp
  server/auth_test.cpp
  server/artifact_files_test.cpp
  server/config_test.cpp
  server/mesh_validation_test.cpp
  server/model_catalog_test.cpp
  server/job_spec_test.cpp
  server/ids_test.cpp
  server/task_pool_test.cpp
  server/event_hub_test.cpp
  server/metrics_label_test.cpp
  server/retention_test.cpp
  server/stream_timer_test.cpp
  server/change_feed_test.cpp)
target_link_libraries(server_test PRIVATE autorig_server autorig::proto assimp::assimp)

autorig_test(server_integration_test integration
  server/test_dirs.cpp
  server/self_signed.cpp
  server/server_integration_test.cpp)
target_link_libraries(server_integration_test PRIVATE autorig_server autorig::proto)

autorig_test(server_limits_integration_test integration
  server/test_dirs.cpp
  server/server_limits_integration_test.cpp)
target_link_libraries(server_limits_integration_test PRIVATE autorig_server autorig::proto)

# The assimp sandbox (sandbox/assimp_sandbox.h) and rig-import.
autorig_test(sandbox_test unit sandbox/assimp_sandbox_test.cpp)
target_link_libraries(sandbox_test PRIVATE autorig::sandbox assimp::assimp)
autorig_needs_rig_import(sandbox_test)
