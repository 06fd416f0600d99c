# mesh export: rigged GLB (glb_writer: the container; skin_influences: top-k weights;
# vertex_normals), and the competition's prediction layout
target_sources(autorig_core PRIVATE
  mesh/glb_writer.cpp mesh/gltf_rig_nodes.cpp mesh/glb_pack.cpp mesh/gltf_rig_export.cpp mesh/skin_influences.cpp mesh/vertex_normals.cpp mesh/glb_export.cpp
  mesh/competition_export.cpp)
