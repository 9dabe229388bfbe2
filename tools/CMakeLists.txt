# `phasecast`: one CLI with a subcommand per job, thin over lib/ and proto/.
find_package(cppzmq REQUIRED)
add_executable(phasecast_cli
  phasecast/main.cpp
  phasecast/cmd_train.cpp
  phasecast/cmd_inspect.cpp
  phasecast/cmd_eval.cpp
  phasecast/cmd_replay.cpp
  phasecast/cmd_listen.cpp
  phasecast/cmd_synth.cpp
  phasecast/inputs.cpp
  phasecast/wire.cpp
)
set_target_properties(phasecast_cli PROPERTIES OUTPUT_NAME phasecast)
target_link_libraries(phasecast_cli PRIVATE phasecast phasecast_proto cppzmq msgpackc-cxx CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json phasecast_warnings)
# The plot helper: found beside the sources in a build tree, installed with the binary.
target_compile_definitions(phasecast_cli PRIVATE
  PHASECAST_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_eval.py")
install(TARGETS phasecast_cli RUNTIME DESTINATION bin)
install(PROGRAMS plot_eval.py DESTINATION bin)
