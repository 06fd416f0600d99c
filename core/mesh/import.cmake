# Import (glTF/GLB/VRM, assimp formats, OBJ, competition npz) and the bone-name maps
# (issue 3 §1-2).  Paths are relative to core/.
find_package(TinyGLTF REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(draco REQUIRED)
find_package(assimp REQUIRED)

set(autorig_import_sources
  rig/name_maps.cpp
  rig/map_rig.cpp
  mesh/asset_checks.cpp
  mesh/asset_builder.cpp
  mesh/bind_pose.cpp
  mesh/gltf_container.cpp
  mesh/gltf_paths.cpp
  mesh/gltf_document.cpp
  mesh/gltf_meshopt.cpp
  mesh/gltf_accessor.cpp
  mesh/gltf_scene.cpp
  mesh/gltf_vrm.cpp
  mesh/gltf_primitive.cpp
  mesh/gltf_draco.cpp
  mesh/gltf_import.cpp
  mesh/zip_reader.cpp
  mesh/pickle_reader.cpp
  mesh/npy_object.cpp
  mesh/npz_import.cpp
  mesh/obj_import.cpp
  mesh/assimp_import.cpp
  mesh/import.cpp
  mesh/asset_codec.cpp
)
target_sources(autorig_core PRIVATE ${autorig_import_sources})
# The same list, absolute, for tests/fuzz/fuzz.cmake (its parser-only library).
list(TRANSFORM autorig_import_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
set_property(GLOBAL PROPERTY AUTORIG_IMPORT_SOURCES ${autorig_import_sources} ${CMAKE_CURRENT_SOURCE_DIR}/io/npy.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/io/bounded_json.cpp)
target_link_libraries(autorig_core PRIVATE
  TinyGLTF::TinyGLTF meshoptimizer::meshoptimizer draco::draco assimp::assimp)
