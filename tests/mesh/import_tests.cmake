# mesh import tests (issue 3 §2): hand-made glTF/GLB files for every error case, npz files
# written by numpy (tests/fixtures/npz, from tests/mesh/make_npz_fixtures.py), OBJ/PLY/STL,
# and COLLADA/FBX made by assimp's exporters (unit); the real characters of ../shared/data
# (data).
find_package(meshoptimizer REQUIRED)
find_package(assimp REQUIRED)
find_package(draco REQUIRED)
autorig_test(mesh_import_test unit
  mesh/gltf_import_test.cpp mesh/gltf_draco_test.cpp mesh/npz_import_test.cpp mesh/assimp_import_test.cpp
  mesh/asset_codec_test.cpp)
# the encoders that make the compressed test files
target_link_libraries(mesh_import_test PRIVATE meshoptimizer::meshoptimizer draco::draco assimp::assimp)
autorig_test(mesh_shared_data_test data mesh/shared_data_test.cpp)
