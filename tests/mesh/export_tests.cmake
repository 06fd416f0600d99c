# mesh export tests: rigged GLB export checked by the glTF skin-rules validator
# (tests/mesh/gltf_validator, which reads with tinygltf), top-k weights, the competition's
# prediction layout (unit).
find_package(TinyGLTF CONFIG REQUIRED)
add_library(autorig_gltf_validator STATIC mesh/gltf_validator.cpp mesh/glb_reader.cpp)
target_include_directories(autorig_gltf_validator PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_gltf_validator
  PUBLIC TinyGLTF::TinyGLTF Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE autorig::warnings)

autorig_test(export_test unit
  mesh/skin_influences_test.cpp mesh/glb_export_test.cpp mesh/gltf_validator_test.cpp
  mesh/competition_export_test.cpp mesh/gltf_rig_export_test.cpp)
target_link_libraries(export_test PRIVATE autorig_gltf_validator PkgConfig::WEBP)

# The same exports through the Khronos glTF-Validator (node + npm package, installed into
# the build tree on first run): label integration.
autorig_test(export_khronos_test integration mesh/khronos_validator_test.cpp)
target_compile_definitions(export_khronos_test PRIVATE
  AUTORIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}" AUTORIG_NODE_DIR="${CMAKE_BINARY_DIR}/node")

# A VALID avatar (../shared/data/valid) imported, mapped to the 22 joints, exported,
# validated and imported again: label data.
autorig_test(export_data_test data mesh/export_data_test.cpp)
target_link_libraries(export_data_test PRIVATE autorig_gltf_validator)

# `rigctl convert` in process (client/convert_command.cpp), on hand-built characters (unit).
autorig_test(convert_command_test unit client/convert_command_test.cpp
  ${PROJECT_SOURCE_DIR}/client/convert_command.cpp)
target_link_libraries(convert_command_test PRIVATE autorig_gltf_validator)

# The untouched avatars of ../shared/data/originals rigged as their own scene: everything
# but the rig round-trips (core/mesh/gltf_rig_export.h): label data.
autorig_test(rigged_scene_data_test data mesh/rigged_scene_data_test.cpp)
target_link_libraries(rigged_scene_data_test PRIVATE autorig_gltf_validator)

# FBX out: the NULL-record repair and a headless Blender import that must deform as our
# LBS (tests/integration/blender_fbx_pose.py): label integration.
autorig_test(fbx_blender_test integration mesh/fbx_blender_test.cpp)
target_compile_definitions(fbx_blender_test PRIVATE AUTORIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
