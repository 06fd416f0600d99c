# libFuzzer targets for the untrusted-input parsers (issue 3 §8).  Needs clang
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
  foreach(target fuzz_gltf fuzz_npz fuzz_npy fuzz_obj fuzz_assimp fuzz_checkpoint)
    add_executable(${target} fuzz/${target}.cpp)
    target_link_libraries(${target} PRIVATE autorig_fuzz_parsers autorig_fuzz_checkpoint ZLIB::ZLIB autorig::warnings)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_executable(autorig_fuzz_seeds fuzz/make_seeds.cpp)
  target_link_libraries(autorig_fuzz_seeds PRIVATE autorig_fuzz_parsers autorig_fuzz_checkpoint meshoptimizer::meshoptimizer draco::draco assimp::assimp)
endif()
