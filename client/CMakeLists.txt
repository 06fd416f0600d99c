find_package(spdlog REQUIRED)

# The client side of rig-server (channel, auth, status → exit code, watch with reconnect,
# chunked upload/download, child processes): rigctl's service commands, rig-loadgen and the
# integration tests share it.
add_library(autorig_client_service STATIC
  service_client.cpp subprocess.cpp http_get.cpp predict_output.cpp job_watch.cpp
  artifact_commands.cpp uint_option.cpp)
add_library(autorig::client_service ALIAS autorig_client_service)
target_link_libraries(autorig_client_service
  PUBLIC autorig::core autorig::proto autorig::predict_layout spdlog::spdlog
  PRIVATE autorig::warnings)

add_executable(rigctl rigctl.cpp
  demo_command.cpp
  eval_command.cpp
  inspect_command.cpp
  synth_command.cpp
  render_command.cpp ortho_render.cpp
  convert_command.cpp
  predict_command.cpp predict_by_reference.cpp
  serve_command.cpp
  job_commands.cpp
  plot_command.cpp
  plot_job_command.cpp
  evaluate_command.cpp
  evaluate_files.cpp
  template_rig.cpp
  export_model_command.cpp
  predict_job_command.cpp
  # [sources: one line a command above this marker]
  )
find_package(OpenSSL REQUIRED)  # serve_command.cpp: the workers' random token
target_link_libraries(rigctl PRIVATE autorig::core autorig::client_service autorig::warnings spdlog::spdlog
  OpenSSL::Crypto)

# The Python client, package autorig (client/python).
add_subdirectory(python)

# The Blender add-on zip (client/blender).
add_subdirectory(blender)
