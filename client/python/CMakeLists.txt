# The Python client (package autorig): its sources and the stubs generated from the protos
# (python3-grpc-tools), assembled in ${CMAKE_BINARY_DIR}/python, which goes on PYTHONPATH.
set(AUTORIG_PYTHON /usr/bin/python3 CACHE FILEPATH "Debian's python3 (grpcio, grpc-tools, numpy)")
set(out ${CMAKE_BINARY_DIR}/python)
set(proto_dir ${PROJECT_SOURCE_DIR}/proto)
set(stubs ${out}/autorig/v1/rig_service_pb2.py ${out}/autorig/v1/rig_service_pb2_grpc.py)
add_custom_command(
  OUTPUT ${stubs} ${out}/autorig/v1/__init__.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${out}/autorig/v1
  COMMAND ${AUTORIG_PYTHON} -m grpc_tools.protoc -I${proto_dir} --python_out=${out} --grpc_python_out=${out}
          autorig/v1/rig_service.proto
  COMMAND ${CMAKE_COMMAND} -E touch ${out}/autorig/v1/__init__.py
  DEPENDS ${proto_dir}/autorig/v1/rig_service.proto
  COMMENT "Python stubs of rig_service.proto")
set(sources __init__.py client.py gltf_pack.py)
set(copies)
foreach(f ${sources})
  add_custom_command(
    OUTPUT ${out}/autorig/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/autorig/${f} ${out}/autorig/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/autorig/${f})
  list(APPEND copies ${out}/autorig/${f})
endforeach()
add_custom_target(autorig_python ALL DEPENDS ${stubs} ${copies})
