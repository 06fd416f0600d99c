cmake_minimum_required(VERSION 3.25)
project(autorig VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# One vectorization setting for the whole build: Eigen's ABI depends on it, so every
# translation unit must agree.  "native" for this machine; "x86-64-v3" for portable images.
set(AUTORIG_ARCH "native" CACHE STRING "value of -march for every target")
add_compile_options(-march=${AUTORIG_ARCH})

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(AUTORIG_BUILD_TESTS "build the GoogleTest suites" ON)
option(AUTORIG_BUILD_BENCH "build rig-bench" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(ZLIB REQUIRED)

add_library(autorig_warnings INTERFACE)
target_compile_options(autorig_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
  -Wnull-dereference -Wimplicit-fallthrough
  # GCC 12 false positive inside its own avx512fintrin.h (_mm512_undefined_*, GCC bug 105593),
  # reached through Eigen's AVX-512 packets; the asan preset and valgrind cover our own code.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized -Wno-uninitialized>)
add_library(autorig::warnings ALIAS autorig_warnings)

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(sandbox)
add_subdirectory(server)
add_subdirectory(worker)
add_subdirectory(client)
if(AUTORIG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(AUTORIG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  include(deploy/deploy.cmake)
endif()
