# The sandbox for assimp's formats (assimp_sandbox.h): rig-import, the child that reads them,
# and the reader that runs it.  rig-server reads requests through it, rig-worker dataset files.
add_library(autorig_sandbox assimp_sandbox.cpp)
add_library(autorig::sandbox ALIAS autorig_sandbox)
target_include_directories(autorig_sandbox PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_sandbox PUBLIC autorig::core PRIVATE absl::strings autorig::warnings)

add_executable(rig-import rig_import_main.cpp)
target_link_libraries(rig-import PRIVATE autorig_sandbox autorig::core absl::strings autorig::warnings)
target_compile_definitions(autorig_sandbox PRIVATE AUTORIG_RIG_IMPORT_PATH="$<TARGET_FILE:rig-import>")
# What runs rig-import needs it built: every executable linking autorig_sandbox.
function(autorig_needs_rig_import target)
  add_dependencies(${target} rig-import)
endfunction()
