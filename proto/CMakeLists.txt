# autorig_proto: the generated messages and gRPC stubs of proto/autorig/v1/*.proto.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(autorig_protos autorig/v1/rig_service.proto autorig/v1/worker_service.proto)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${generated_dir})

set(generated_sources)
foreach(proto ${autorig_protos})
  string(REGEX REPLACE "\\.proto$" "" stem ${proto})
  set(outputs ${generated_dir}/${stem}.pb.cc ${generated_dir}/${stem}.pb.h
              ${generated_dir}/${stem}.grpc.pb.cc ${generated_dir}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${generated_dir}
      --grpc_out=${generated_dir}
      --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto} ${autorig_protos}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    COMMENT "protoc ${proto}")
  list(APPEND generated_sources ${outputs})
endforeach()

add_library(autorig_proto ${generated_sources})
add_library(autorig::proto ALIAS autorig_proto)
# Generated code: the project's warnings are not applied to it.
target_include_directories(autorig_proto SYSTEM PUBLIC ${generated_dir})
target_link_libraries(autorig_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# autorig_predict_layout: a PredictResponse back into a rig and the competition's npy layout,
# shared by rigctl and rig-worker (batch-prediction results).
add_library(autorig_predict_layout convert/predict_layout.cpp convert/predict_options.cpp)
add_library(autorig::predict_layout ALIAS autorig_predict_layout)
target_include_directories(autorig_predict_layout PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(autorig_predict_layout PUBLIC autorig::core autorig::proto PRIVATE autorig::warnings)
