# libFuzzer targets for the untrusted-input parsers (issue 3 §8) and, since issue 15, the
# Predict admission, the dataset unpacker and the train config.  Needs clang
# (-fsanitize=fuzzer; Debian: clang-14 + libclang-rt-14-dev).  tests/fuzz/run.sh configures
# build/fuzz with clang, ASan + UBSan and coverage instrumentation, builds these and runs
# each for a fixed time.
option(AUTORIG_FUZZ "build the libFuzzer targets (clang only)" OFF)
if(AUTORIG_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "AUTORIG_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++); see tests/fuzz/run.sh")
  endif()
  # The parsers alone (core/mesh/import.cmake's sources + core/io/npy.cpp): the fuzz build
  # then does not depend on the rest of core compiling with clang.
  find_package(TinyGLTF REQUIRED)
  find_package(meshoptimizer REQUIRED)
  find_package(draco REQUIRED)
  find_package(assimp REQUIRED)
  get_property(parser_sources GLOBAL PROPERTY AUTORIG_IMPORT_SOURCES)
  add_library(autorig_fuzz_parsers STATIC ${parser_sources})
  target_include_directories(autorig_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(autorig_fuzz_parsers
    PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json absl::status absl::statusor
    PRIVATE ZLIB::ZLIB TinyGLTF::TinyGLTF meshoptimizer::meshoptimizer draco::draco assimp::assimp autorig::warnings)
  # The checkpoint loader and what it needs of core/nn.
  add_library(autorig_fuzz_checkpoint STATIC
    ${PROJECT_SOURCE_DIR}/core/nn/checkpoint.cpp ${PROJECT_SOURCE_DIR}/core/nn/optimizer.cpp)
  target_link_libraries(autorig_fuzz_checkpoint PUBLIC autorig_fuzz_parsers PRIVATE ZLIB::ZLIB autorig::warnings)
  # The protobuf messages alone (no gRPC stubs), generated here from proto/ into this build
  # directory: the server's and worker's sources below include them as autorig/v1/*.pb.h.
  find_package(Protobuf REQUIRED)
  set(fuzz_proto_dir ${CMAKE_CURRENT_BINARY_DIR}/fuzz_proto)
  file(MAKE_DIRECTORY ${fuzz_proto_dir})
  set(fuzz_protos ${PROJECT_SOURCE_DIR}/proto/autorig/v1/rig_service.proto ${PROJECT_SOURCE_DIR}/proto/autorig/v1/worker_service.proto)
  set(fuzz_proto_sources)
  foreach(stem rig_service worker_service)
    set(outputs ${fuzz_proto_dir}/autorig/v1/${stem}.pb.cc ${fuzz_proto_dir}/autorig/v1/${stem}.pb.h)
    add_custom_command(
      OUTPUT ${outputs}
      COMMAND protobuf::protoc --proto_path=${PROJECT_SOURCE_DIR}/proto --cpp_out=${fuzz_proto_dir} autorig/v1/${stem}.proto
      DEPENDS ${fuzz_protos}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/proto
      COMMENT "protoc ${stem}.proto (fuzz build)")
    list(APPEND fuzz_proto_sources ${outputs})
  endforeach()
  add_library(autorig_fuzz_proto STATIC ${fuzz_proto_sources})
  target_include_directories(autorig_fuzz_proto SYSTEM PUBLIC ${fuzz_proto_dir})  # generated: no project warnings
  target_link_libraries(autorig_fuzz_proto PUBLIC protobuf::libprotobuf)
  # Admission of a PredictRequest (server/mesh_validation.cpp) and what it needs beyond the
  # parsers: the rigger's input checks, the options check, the sandbox hook, and the
  # rigged-export sources that hold is_gltf_family.
  add_library(autorig_fuzz_server STATIC
    ${PROJECT_SOURCE_DIR}/server/mesh_validation.cpp ${PROJECT_SOURCE_DIR}/sandbox/assimp_sandbox.cpp
    ${PROJECT_SOURCE_DIR}/proto/convert/predict_options.cpp
    ${PROJECT_SOURCE_DIR}/core/predict/rig_input.cpp ${PROJECT_SOURCE_DIR}/core/mesh/normalize.cpp
    ${PROJECT_SOURCE_DIR}/core/mesh/gltf_rig_export.cpp ${PROJECT_SOURCE_DIR}/core/mesh/glb_export.cpp
    ${PROJECT_SOURCE_DIR}/core/mesh/glb_pack.cpp ${PROJECT_SOURCE_DIR}/core/mesh/glb_writer.cpp
    ${PROJECT_SOURCE_DIR}/core/mesh/gltf_rig_nodes.cpp ${PROJECT_SOURCE_DIR}/core/mesh/skin_influences.cpp
    ${PROJECT_SOURCE_DIR}/core/mesh/vertex_normals.cpp ${PROJECT_SOURCE_DIR}/core/mesh/webp_fallback.cpp)
  target_link_libraries(autorig_fuzz_server
    PUBLIC autorig_fuzz_parsers autorig_fuzz_proto absl::strings
    PRIVATE TinyGLTF::TinyGLTF PkgConfig::WEBP autorig::warnings)
  # The train config (core/train/train_config.cpp) and the dataset unpacker
  # (worker/train_job.cpp), with the model registry they ask for model kinds, which brings
  # the models and the layers of core/nn (not its optimizer or checkpoints).
  get_target_property(core_sources autorig_core SOURCES)
  set(fuzz_model_sources)
  foreach(source ${core_sources})
    if(source MATCHES "^(models|nn)/" AND NOT source MATCHES "^nn/(optimizer|lr_schedule|checkpoint)\\.cpp$")
      list(APPEND fuzz_model_sources ${PROJECT_SOURCE_DIR}/core/${source})
    endif()
  endforeach()
  add_library(autorig_fuzz_train STATIC
    ${PROJECT_SOURCE_DIR}/core/train/train_config.cpp ${PROJECT_SOURCE_DIR}/worker/train_job.cpp ${fuzz_model_sources})
  target_link_libraries(autorig_fuzz_train
    PUBLIC autorig_fuzz_parsers autorig_fuzz_proto absl::strings Threads::Threads PRIVATE autorig::warnings)
  set(fuzz_libraries_fuzz_predict_request autorig_fuzz_server)
  set(fuzz_libraries_fuzz_dataset autorig_fuzz_train)
  set(fuzz_libraries_fuzz_train_config autorig_fuzz_train)
  foreach(target fuzz_gltf fuzz_npz fuzz_npy fuzz_obj fuzz_assimp fuzz_checkpoint
                 fuzz_predict_request fuzz_dataset fuzz_train_config)
    add_executable(${target} fuzz/${target}.cpp)
    target_link_libraries(${target} PRIVATE ${fuzz_libraries_${target}} autorig_fuzz_parsers autorig_fuzz_checkpoint
                                            ZLIB::ZLIB autorig::warnings)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_executable(autorig_fuzz_seeds fuzz/make_seeds.cpp ${PROJECT_SOURCE_DIR}/core/io/zip_writer.cpp)
  target_link_libraries(autorig_fuzz_seeds PRIVATE autorig_fuzz_parsers autorig_fuzz_checkpoint autorig_fuzz_proto
                                                   meshoptimizer::meshoptimizer draco::draco assimp::assimp ZLIB::ZLIB)
endif()
