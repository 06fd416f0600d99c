# rig-bench: model latency / GFLOP/s / heap allocations, and an Eigen sgemm probe.
# bench/run.sh runs it next to bench/torch_bench.py; results in docs/performance.md.

# The counting allocator (alloc_count.h).  -fno-builtin: GCC must not turn the forwarding
# bodies into calls of the very functions they define.
add_library(rig_alloc_count_obj OBJECT alloc_count.cpp)
target_include_directories(rig_alloc_count_obj PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_options(rig_alloc_count_obj PRIVATE -fno-builtin)
set_target_properties(rig_alloc_count_obj PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(rig_alloc_count_obj PRIVATE autorig::warnings)

add_executable(rig-bench rig_bench.cpp flops.cpp fma_peak.cpp alloc_new.cpp
  $<TARGET_OBJECTS:rig_alloc_count_obj>)
target_include_directories(rig-bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(rig-bench PRIVATE autorig::core autorig::warnings)
set_source_files_properties(alloc_new.cpp PROPERTIES COMPILE_OPTIONS -fno-builtin)

# The same counters as an LD_PRELOAD library for the PyTorch process (torch_bench.py).
add_library(rig_alloc_count SHARED $<TARGET_OBJECTS:rig_alloc_count_obj>)
add_dependencies(rig-bench rig_alloc_count)
# -rdynamic: symbol names in `rig-bench --trace-allocs` backtraces.
set_target_properties(rig-bench PROPERTIES ENABLE_EXPORTS ON)

# rig-loadgen: concurrent Predict clients against a running rig-server (bench/rig_loadgen.cpp).
add_executable(rig-loadgen rig_loadgen.cpp)
target_link_libraries(rig-loadgen PRIVATE autorig::client_service autorig::warnings)
