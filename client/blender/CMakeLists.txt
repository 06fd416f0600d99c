# The Blender add-on as an installable zip: autorig_blender/__init__.py with the Python
# client (package autorig and its generated stubs, client/python) bundled beside it.
set(stage ${CMAKE_BINARY_DIR}/blender/stage)
set(zip ${CMAKE_BINARY_DIR}/blender/autorig_blender.zip)
file(MAKE_DIRECTORY ${stage})
file(GLOB client_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/client/python/autorig/*.py)
add_custom_command(
  OUTPUT ${zip}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${stage}/autorig_blender
  COMMAND ${CMAKE_COMMAND} -E make_directory ${stage}/autorig_blender
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/autorig_blender/__init__.py ${stage}/autorig_blender/
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_BINARY_DIR}/python/autorig ${stage}/autorig_blender/autorig
  COMMAND ${CMAKE_COMMAND} -E tar cf ${zip} --format=zip autorig_blender
  WORKING_DIRECTORY ${stage}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/autorig_blender/__init__.py ${client_sources}
          ${PROJECT_SOURCE_DIR}/proto/autorig/v1/rig_service.proto
  COMMENT "Blender add-on ${zip}")
add_custom_target(autorig_blender_addon ALL DEPENDS ${zip})
add_dependencies(autorig_blender_addon autorig_python)
