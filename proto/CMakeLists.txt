# The wire messages of phasecastd and their msgpack codecs (docs/protocol.md), shared by
# the daemon and every tool. No sockets here either: ZeroMQ lives in daemon/ and tools/.
add_library(phasecast_proto src/codec.cpp src/control.cpp src/messages.cpp)
add_library(phasecast::proto ALIAS phasecast_proto)
target_include_directories(phasecast_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(phasecast_proto PUBLIC MSGPACK_NO_BOOST)
target_link_libraries(phasecast_proto PRIVATE msgpackc-cxx phasecast_warnings)
