# The wire messages of phasecastd and their msgpack codecs (docs/protocol.md), shared by
# the daemon and every tool, and the CURVE certificates they authenticate with. No sockets
# here: ZeroMQ's sockets live in daemon/ and tools/; proto uses only its key functions.
find_package(cppzmq REQUIRED)
add_library(phasecast_proto src/codec.cpp src/control.cpp src/curve.cpp src/messages.cpp)
add_library(phasecast::proto ALIAS phasecast_proto)
target_include_directories(phasecast_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(phasecast_proto PUBLIC MSGPACK_NO_BOOST)
target_link_libraries(phasecast_proto PUBLIC phasecast PRIVATE msgpackc-cxx libzmq fmt::fmt phasecast_warnings)
