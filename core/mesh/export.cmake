# mesh export: rigged GLB (glb_writer: the container; skin_influences: top-k weights;
# vertex_normals), and the competition's prediction layout
target_sources(autorig_core PRIVATE
  mesh/glb_writer.cpp mesh/gltf_rig_nodes.cpp mesh/glb_pack.cpp mesh/assimp_gltf.cpp mesh/self_contained.cpp mesh/fbx_export.cpp mesh/webp_fallback.cpp mesh/gltf_rig_export.cpp mesh/skin_influences.cpp mesh/vertex_normals.cpp mesh/glb_export.cpp
  mesh/competition_export.cpp)
# WebP decoding for the PNG fallbacks of EXT_texture_webp textures (webp_fallback.h).
find_package(PkgConfig REQUIRED)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET GLOBAL libwebp)  # GLOBAL: tests encode WebP too
target_link_libraries(autorig_core PRIVATE PkgConfig::WEBP)
