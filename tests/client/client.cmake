# rigctl's own tests.
# rigctl's client layer against an in-process fake RigService whose streams break on
# purpose (unit: about a second).
autorig_test(client_service_test unit client/service_client_test.cpp)
target_link_libraries(client_service_test PRIVATE autorig::client_service autorig::proto)

# rigctl evaluate and export-model, compiled in-process (unit: seconds, synthetic data).
autorig_test(evaluate_command_test unit client/evaluate_test.cpp
  ${PROJECT_SOURCE_DIR}/client/evaluate_command.cpp ${PROJECT_SOURCE_DIR}/client/evaluate_files.cpp ${PROJECT_SOURCE_DIR}/client/template_rig.cpp
  ${PROJECT_SOURCE_DIR}/client/export_model_command.cpp)
target_link_libraries(evaluate_command_test PRIVATE autorig::client_service)  # spdlog

# rigctl evaluate --character: single files, KayKit scored on its found joints (data: seconds).
autorig_test(evaluate_files_test data client/evaluate_files_test.cpp ${PROJECT_SOURCE_DIR}/client/evaluate_files.cpp ${PROJECT_SOURCE_DIR}/client/template_rig.cpp)

# The served pair in models/ against the template floor on real avatars (data: ~30 s).
autorig_test(shipped_models_test data client/shipped_models_test.cpp
  ${PROJECT_SOURCE_DIR}/client/evaluate_command.cpp ${PROJECT_SOURCE_DIR}/client/evaluate_files.cpp ${PROJECT_SOURCE_DIR}/client/template_rig.cpp)
target_link_libraries(shipped_models_test PRIVATE autorig::client_service)  # spdlog
