# rig-server: gRPC services, admission, batching, the SQLite job store, artifacts, metrics.
# autorig_server holds everything (tests link it); rig-server is main.cpp on top.
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)  # auth.cpp: constant-time token comparison
find_package(spdlog REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)

add_library(autorig_server
  # foundations
  config.cpp
  cli.cpp
  ids.cpp
  sqlite.cpp
  artifact_files.cpp
  auth.cpp
  task_pool.cpp
  stream_timer.cpp
  # durable state
  job_store.cpp
  job_store_leases.cpp
  job_store_catalog.cpp
  job_store_retention.cpp
  retention.cpp
  job_spec.cpp
  model_catalog.cpp
  # predict path
  mesh_validation.cpp
  predict_queue.cpp
  # workers and leases
  worker_registry.cpp
  lease_manager.cpp
  work_dispatcher.cpp
  event_hub.cpp
  change_feed.cpp
  # gRPC edge
  metrics.cpp
  metrics_interceptor.cpp
  rig_service.cpp
  rig_service_jobs.cpp
  watch_job_reactor.cpp
  artifact_streams.cpp
  worker_service.cpp
  server.cpp)
add_library(autorig::server ALIAS autorig_server)
target_link_libraries(autorig_server
  PUBLIC autorig::core autorig::sandbox autorig::proto autorig::predict_layout gRPC::grpc++ gRPC::grpc++_reflection SQLite::SQLite3 OpenSSL::Crypto
         spdlog::spdlog prometheus-cpp::core prometheus-cpp::pull
  PRIVATE autorig::warnings)


add_executable(rig-server main.cpp)
target_link_libraries(rig-server PRIVATE autorig_server autorig::warnings)
autorig_needs_rig_import(rig-server)
target_compile_definitions(rig-server PRIVATE AUTORIG_DEFAULT_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
