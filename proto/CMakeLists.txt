# proto/: the service contract, generated once into one library shared by server/ and client/.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

set(SPARSEPLAN_PROTOS
  ${CMAKE_CURRENT_SOURCE_DIR}/sparseplan/v1/types.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/sparseplan/v1/planner.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/sparseplan/v1/models.proto
)
set(GRPC_PROTO_ROOT /usr/share/grpc-proto)
set(HEALTH_PROTO ${GRPC_PROTO_ROOT}/grpc/health/v1/health.proto)
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${GEN_DIR})

set(GEN_SRCS)
set(GEN_HDRS)
foreach(proto ${SPARSEPLAN_PROTOS} ${HEALTH_PROTO})
  if(proto STREQUAL HEALTH_PROTO OR proto MATCHES "grpc/health")
    set(root ${GRPC_PROTO_ROOT})
  else()
    set(root ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
  file(RELATIVE_PATH rel ${root} ${proto})
  string(REGEX REPLACE "\\.proto$" "" base ${rel})
  set(outs ${GEN_DIR}/${base}.pb.cc ${GEN_DIR}/${base}.pb.h ${GEN_DIR}/${base}.grpc.pb.cc ${GEN_DIR}/${base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --proto_path=${GRPC_PROTO_ROOT}
      --cpp_out=${GEN_DIR} --grpc_out=${GEN_DIR}
      --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
      ${proto}
    DEPENDS ${proto} ${SPARSEPLAN_PROTOS}
    COMMENT "protoc ${rel}")
  list(APPEND GEN_SRCS ${GEN_DIR}/${base}.pb.cc ${GEN_DIR}/${base}.grpc.pb.cc)
  list(APPEND GEN_HDRS ${GEN_DIR}/${base}.pb.h ${GEN_DIR}/${base}.grpc.pb.h)
endforeach()

add_library(sparseplan_proto ${GEN_SRCS})
# The generated headers, included as "sparseplan/v1/planner.pb.h" (and "grpc/health/v1/health.pb.h");
# installed under include/sparseplan/ with the client's.
target_sources(sparseplan_proto PUBLIC FILE_SET HEADERS BASE_DIRS ${GEN_DIR} FILES ${GEN_HDRS})
target_link_libraries(sparseplan_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to warn about.
target_compile_options(sparseplan_proto PRIVATE -w)
