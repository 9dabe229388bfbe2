# `phasecast`: one CLI with a subcommand per job, thin over lib/ and proto/.
find_package(cppzmq REQUIRED)
# The CLI's side of the wire (the client library's sockets, the stop signal, recordings),
# shared with the integration tests.
add_library(phasecast_cli_wire STATIC phasecast/wire.cpp)
target_include_directories(phasecast_cli_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/phasecast)
target_link_libraries(phasecast_cli_wire PUBLIC phasecast phasecast::client PRIVATE msgpackc-cxx spdlog::spdlog
                      phasecast_warnings)

# What `phasecast view` shows (no sockets: unit-tested on its own), and the live score it
# shares with `listen`.
add_library(phasecast_cli_view STATIC phasecast/view_state.cpp phasecast/score.cpp)
target_include_directories(phasecast_cli_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/phasecast)
target_link_libraries(phasecast_cli_view PUBLIC phasecast_proto PRIVATE nlohmann_json::nlohmann_json fmt::fmt
                      phasecast_warnings)

# The view's web server: websocketpp on standalone asio (both header-only; Debian's
# libwebsocketpp-dev and libasio-dev), three.js from libjs-three at run time.
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED DOC "standalone asio (Debian: libasio-dev)")
find_path(WEBSOCKETPP_INCLUDE_DIR websocketpp/server.hpp REQUIRED DOC "websocketpp (Debian: libwebsocketpp-dev)")
find_package(Threads REQUIRED)

add_library(phasecast_web_server STATIC phasecast/web_server.cpp)
set_target_properties(phasecast_web_server PROPERTIES CXX_STANDARD 17 UNITY_BUILD OFF)  # web_server.h says why
target_include_directories(phasecast_web_server SYSTEM PRIVATE ${ASIO_INCLUDE_DIR} ${WEBSOCKETPP_INCLUDE_DIR})
target_link_libraries(phasecast_web_server PRIVATE Threads::Threads phasecast_warnings)

add_executable(phasecast_cli
  phasecast/main.cpp
  phasecast/cmd_view.cpp
  phasecast/cmd_train.cpp
  phasecast/cmd_inspect.cpp
  phasecast/cmd_eval.cpp
  phasecast/cmd_replay.cpp
  phasecast/cmd_listen.cpp
  phasecast/cmd_synth.cpp
  phasecast/cmd_loadgen.cpp
  phasecast/ceiling.cpp
  phasecast/endpoints.cpp
  phasecast/load.cpp
  phasecast/soak.cpp
  phasecast/cmd_ctl.cpp
  phasecast/cmd_keys.cpp
  phasecast/inputs.cpp
  phasecast/plot.cpp
)
set_target_properties(phasecast_cli PROPERTIES OUTPUT_NAME phasecast)
target_link_libraries(phasecast_cli PRIVATE phasecast_cli_wire phasecast_cli_view phasecast_web_server phasecast_training
                      CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json phasecast_warnings)
# The plot helper: installed beside the binary; a build tree finds it in the sources
# (phasecast/plot.h).
target_compile_definitions(phasecast_cli PRIVATE
  PHASECAST_SOURCE_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_eval.py" PHASECAST_BUILD_DIR="${PROJECT_BINARY_DIR}"
  PHASECAST_SOURCE_VIEW_DIR="${CMAKE_CURRENT_SOURCE_DIR}/view")
install(TARGETS phasecast_cli RUNTIME DESTINATION bin)
install(PROGRAMS plot_eval.py DESTINATION bin)
install(FILES view/index.html view/view.js DESTINATION share/phasecast/view)
