find_package(GTest REQUIRED)
include(GoogleTest)

# Fast unit tests on synthetic data made inside each test.
add_executable(phasecast_unit_tests
  unit/test_mocap.cpp
  unit/test_skeleton.cpp
  unit/test_bvh.cpp
  unit/test_reference_angles.cpp
  unit/test_signal.cpp
  unit/test_alignment.cpp
  unit/test_gp.cpp
  unit/test_factorisation.cpp
  unit/test_model.cpp
  unit/test_style_match.cpp
  unit/test_root_motion.cpp
  unit/test_root_model.cpp
  unit/test_body_forecast.cpp
  unit/test_training.cpp
  unit/test_filter.cpp
  unit/test_basis.cpp
  unit/test_estimator.cpp
  unit/test_estimator_root.cpp
  unit/test_evaluation.cpp
  unit/test_offline.cpp
  unit/test_kernel.cpp
  unit/estimator/test_ring.cpp
  unit/estimator/test_change_detector.cpp
  unit/estimator/test_cycle_memory.cpp
  unit/estimator/test_hold_fallback.cpp
  unit/estimator/test_residual_carry.cpp
  unit/estimator/test_forecast_noise.cpp
  unit/estimator/test_frame_history.cpp
  unit/estimator/test_online_em.cpp
  unit/estimator/test_forecaster.cpp
  unit/estimator/test_measurement.cpp
  unit/estimator/test_acquisition.cpp
  unit/estimator/test_root_tracker.cpp
)
target_link_libraries(phasecast_unit_tests PRIVATE phasecast_training msgpackc-cxx ZLIB::ZLIB GTest::gtest_main phasecast_warnings)
# lib/src for the white-box test of the kernels' internal helpers (test_kernel.cpp).
target_include_directories(phasecast_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/lib/src)
gtest_discover_tests(phasecast_unit_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# The wire codecs (proto/).
add_executable(phasecast_proto_tests unit/test_proto.cpp unit/test_curve.cpp unit/test_client.cpp unit/test_view_state.cpp)
target_link_libraries(phasecast_proto_tests PRIVATE phasecast_client phasecast_cli_view nlohmann_json::nlohmann_json msgpackc-cxx GTest::gtest_main phasecast_warnings)
gtest_discover_tests(phasecast_proto_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# The daemon's stream logic and configuration (no sockets).
add_executable(phasecast_daemon_tests daemon/test_streams.cpp daemon/test_outputs.cpp daemon/test_model_loader.cpp daemon/test_gatekeeper.cpp
               daemon/test_metrics.cpp)
target_link_libraries(phasecast_daemon_tests PRIVATE phasecastd_core msgpackc-cxx GTest::gtest_main phasecast_warnings)
target_compile_definitions(phasecast_daemon_tests PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           PHASECAST_DEFAULT_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
target_include_directories(phasecast_daemon_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
gtest_discover_tests(phasecast_daemon_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
# Its hot path allocates nothing (malloc counting replaces malloc: its own binary).
add_executable(phasecast_daemon_runtime_tests daemon/test_streams_runtime.cpp)
target_link_libraries(phasecast_daemon_runtime_tests PRIVATE phasecastd_core msgpackc-cxx GTest::gtest_main phasecast_warnings)
target_include_directories(phasecast_daemon_runtime_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(phasecast_daemon_runtime_tests PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(phasecast_daemon_runtime_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Integration: the real phasecastd and tools as processes on 127.0.0.1 (free ports).
add_executable(phasecast_integration_tests integration/test_daemon.cpp integration/test_fairness.cpp integration/test_reload.cpp
               integration/test_tools.cpp integration/test_security.cpp integration/test_memory.cpp
               integration/test_service.cpp integration/test_client.cpp integration/test_metrics.cpp)
target_link_libraries(phasecast_integration_tests PRIVATE phasecast_training phasecastd_core phasecast_cli_wire msgpackc-cxx ZLIB::ZLIB nlohmann_json::nlohmann_json
                      GTest::gtest_main phasecast_warnings)
target_include_directories(phasecast_integration_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(phasecast_integration_tests PRIVATE
  PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PHASECAST_DEFAULT_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  PHASECASTD="$<TARGET_FILE:phasecastd>"
  PHASECASTD_UNIT="${PROJECT_BINARY_DIR}/daemon/phasecastd.service"
  PHASECAST_CLI="$<TARGET_FILE:phasecast_cli>")
add_dependencies(phasecast_integration_tests phasecastd phasecast_cli)
# The tests that time the daemon against real-time deadlines (fairness under a flood, a
# stalled subscriber, the soak, loadgen's every forecast and the streams a ramp sustains)
# share a lock with the leave-one-style-out data test, whose two training threads would
# otherwise starve the daemon they time (a sanitized daemon beside them once shed a frame
# of a 4-stream ramp, 370 ms behind).
set(PHASECAST_TIMED_TESTS "Fairness.*:Memory.*:Tools.ASoak*:Tools.Loadgen*")
gtest_discover_tests(phasecast_integration_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-${PHASECAST_TIMED_TESTS}"
                     PROPERTIES LABELS integration TIMEOUT 300)
gtest_discover_tests(phasecast_integration_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "${PHASECAST_TIMED_TESTS}"
                     PROPERTIES LABELS integration TIMEOUT 300 RESOURCE_LOCK training_threads)

# Run-time properties (allocation counting replaces malloc: its own binary).
find_package(Threads REQUIRED)
add_executable(phasecast_runtime_tests unit/test_runtime.cpp)
target_link_libraries(phasecast_runtime_tests PRIVATE phasecast_training GTest::gtest_main Threads::Threads phasecast_warnings)
target_include_directories(phasecast_runtime_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
gtest_discover_tests(phasecast_runtime_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

# Data tests on the real CMU trials (PHASECAST_DATA, default ../shared/data beside the
# checkout). They skip with a visible message when the data is absent.
add_executable(phasecast_data_tests data/test_cmu.cpp data/test_kinematics.cpp data/test_bandai.cpp)
target_link_libraries(phasecast_data_tests PRIVATE phasecast_training GTest::gtest_main nlohmann_json::nlohmann_json
                      phasecast_warnings)
target_include_directories(phasecast_data_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(phasecast_data_tests PRIVATE
  PHASECAST_DEFAULT_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  PHASECAST_CLI="$<TARGET_FILE:phasecast_cli>"
  PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(phasecast_data_tests phasecast_cli)
# COST: the leave-one-style-out test trains 15 models (minutes under the sanitizers), so
# it starts first, beside the fuzzing build, rather than last, alone.
gtest_discover_tests(phasecast_data_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "-BandaiData.LeaveOne*" PROPERTIES LABELS data)
gtest_discover_tests(phasecast_data_tests DISCOVERY_TIMEOUT 60 TEST_FILTER "BandaiData.LeaveOne*"
                     PROPERTIES LABELS data COST 50000 RESOURCE_LOCK training_threads)

# Benchmarks (numbers in README.md come from a Release build of these).
find_package(benchmark REQUIRED)
add_executable(phasecast_bench bench/bench_estimator.cpp bench/bench_codec.cpp)
target_link_libraries(phasecast_bench PRIVATE phasecast_training phasecast_proto benchmark::benchmark phasecast_warnings)
target_include_directories(phasecast_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(phasecast_bench PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(phasecast_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/bench)

# The developer scripts (tools/*.sh): they parse, crossval.sh answers --help, bench.sh runs.
add_test(NAME Tools.DeveloperScripts
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_scripts.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(Tools.DeveloperScripts PROPERTIES LABELS integration TIMEOUT 120)

# The Python client (python/phasecast) against a real phasecastd, with Debian's pytest.
add_test(NAME Python.ClientAgainstARealDaemon
         COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/python/tests)
set_tests_properties(Python.ClientAgainstARealDaemon PROPERTIES LABELS integration TIMEOUT 180
                     ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python;PHASECASTD=$<TARGET_FILE:phasecastd>")

# cmake --install into a fresh prefix: what it puts there, the Python client importable, and
# the prefix moved elsewhere still serving its own model.
add_test(NAME Tools.AnInstallHoldsTheBinariesModelAndPythonClientAndMayBeMoved
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_install.sh ${PROJECT_BINARY_DIR})
set_tests_properties(Tools.AnInstallHoldsTheBinariesModelAndPythonClientAndMayBeMoved PROPERTIES LABELS integration TIMEOUT 120)

# The C++ client library from a client-only build's install, moved: the example planner
# (find_package) and the README's snippet (pkg-config) built from it and run against a daemon.
add_test(NAME Tools.TheClientLibraryInstallsAloneAndItsConsumersReadADaemon
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_client_install.sh ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:phasecastd> $<TARGET_FILE:phasecast_cli>)
set_tests_properties(Tools.TheClientLibraryInstallsAloneAndItsConsumersReadADaemon PROPERTIES LABELS integration TIMEOUT 300)

# phasecast view against a real daemon and a replayed walk: the page, three.js, and the
# states over a WebSocket.
add_test(NAME Tools.TheViewServesItsPageAndStreamsStatesOverAWebSocket
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_view.py $<TARGET_FILE:phasecastd>
                 $<TARGET_FILE:phasecast_cli> ${PROJECT_SOURCE_DIR})
set_tests_properties(Tools.TheViewServesItsPageAndStreamsStatesOverAWebSocket PROPERTIES LABELS integration TIMEOUT 120)

# The same in headless Chromium (Debian's; skipped, visibly, where it is not installed): the
# page's counters, the badge's colour at a walk-to-run switch, and the colours of the bones
# and the ghost where the page drew them, in a screenshot (tests/view.png; the README's).
add_test(NAME Tools.TheViewDrawsTheSkeletonGhostAndStatusInChromium
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_view_browser.py $<TARGET_FILE:phasecastd>
                 $<TARGET_FILE:phasecast_cli> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/view.png)
set_tests_properties(Tools.TheViewDrawsTheSkeletonGhostAndStatusInChromium PROPERTIES LABELS integration TIMEOUT 120
                     SKIP_RETURN_CODE 77)

# The Debian package: built by CPack, its contents and dependencies, unpacked and run.
add_test(NAME Tools.TheDebianPackageHoldsTheInstallAndRunsUnpacked
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_package.sh ${PROJECT_BINARY_DIR})
set_tests_properties(Tools.TheDebianPackageHoldsTheInstallAndRunsUnpacked PROPERTIES LABELS integration TIMEOUT 300)

# The README's main command, minus its install and build: tools/setup.sh demo-run on this
# build, phasecastd on the shipped default model with a replayed stream (the synthetic
# walk that turns into a run, so that it takes seconds), listened to and stopped cleanly.
# RUN_SERIAL: the demo uses the daemon's default ports, 127.0.0.1:5555-5557.
add_test(NAME Tools.DemoRunsEndToEndOnTheShippedModel
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_demo.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(Tools.DemoRunsEndToEndOnTheShippedModel PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)

# Fuzz targets (tests/fuzz/README.md). Their entry points are built into every build, and
# the suite replays the recorded inputs through them; with PHASECAST_FUZZ (clang), each is
# also a libFuzzer binary that ctest runs for PHASECAST_FUZZ_SECONDS (label fuzz).
add_library(phasecast_fuzz_entries STATIC fuzz/entries.cpp)
target_link_libraries(phasecast_fuzz_entries PUBLIC phasecastd_streams PRIVATE phasecast_warnings)
target_compile_definitions(phasecast_fuzz_entries PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(phasecast_fuzz_replay fuzz/test_fuzz_inputs.cpp)
target_link_libraries(phasecast_fuzz_replay PRIVATE phasecast_fuzz_entries GTest::gtest_main phasecast_warnings)
target_compile_definitions(phasecast_fuzz_replay PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(phasecast_fuzz_replay DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)

if(PHASECAST_FUZZ)
  add_executable(phasecast_fuzz_seeds fuzz/make_seeds.cpp)
  target_link_libraries(phasecast_fuzz_seeds PRIVATE phasecast_proto phasecast_warnings)
  target_compile_definitions(phasecast_fuzz_seeds PRIVATE PHASECAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME Fuzz.Seeds COMMAND phasecast_fuzz_seeds ${PROJECT_BINARY_DIR}/corpus)
  set_tests_properties(Fuzz.Seeds PROPERTIES LABELS fuzz FIXTURES_SETUP fuzz_seeds)
  add_custom_target(phasecast_fuzzers)
  add_dependencies(phasecast_fuzzers phasecast_fuzz_seeds)
  foreach(target pose control model mocap config frame)
    add_executable(fuzz_${target} fuzz/fuzz_main.cpp)
    target_compile_definitions(fuzz_${target} PRIVATE PHASECAST_FUZZ_TARGET=${target})
    target_link_libraries(fuzz_${target} PRIVATE phasecast_fuzz_entries)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    add_dependencies(phasecast_fuzzers fuzz_${target})
    # A writable corpus in the build tree (libFuzzer adds what it finds to the first
    # directory), then the text seeds of the source tree; a crash's input lands in
    # fuzz-artifacts/ and fails the test.
    set(corpus ${PROJECT_BINARY_DIR}/corpus/${target})
    file(MAKE_DIRECTORY ${corpus} ${PROJECT_BINARY_DIR}/fuzz-artifacts)
    set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${target})
    if(NOT EXISTS ${seeds})
      set(seeds "")
    endif()
    add_test(NAME Fuzz.${target}
             COMMAND fuzz_${target} -max_total_time=${PHASECAST_FUZZ_SECONDS} -rss_limit_mb=2048 -timeout=10
                     -dict=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/msgpack.dict
                     -artifact_prefix=${PROJECT_BINARY_DIR}/fuzz-artifacts/${target}- ${corpus} ${seeds})
    set_tests_properties(Fuzz.${target} PROPERTIES LABELS fuzz FIXTURES_REQUIRED fuzz_seeds
                         TIMEOUT 600)
  endforeach()
endif()

# In the suite's own build: the fuzzing build made and run for PHASECAST_SUITE_FUZZ_SECONDS
# per target when clang is there (tools/setup.sh installs it), else a visible skip.
set(PHASECAST_SUITE_FUZZ_SECONDS 3 CACHE STRING "How long the suite's Fuzz.EveryTargetRunsCleanForItsTime runs each fuzz target, seconds")
if(NOT PHASECAST_FUZZ)
  find_program(PHASECAST_CLANGXX NAMES clang++-14 clang++)
  if(PHASECAST_CLANGXX)
    add_test(NAME Fuzz.EveryTargetRunsCleanForItsTime
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzzers.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/fuzz
                     ${PHASECAST_CLANGXX} ${PHASECAST_SUITE_FUZZ_SECONDS})
  else()
    add_test(NAME Fuzz.EveryTargetRunsCleanForItsTime
             COMMAND sh -c "echo 'SKIPPED: clang++ not found: the fuzz targets do not run (tools/setup.sh deps installs clang-14)'; exit 77")
    set_tests_properties(Fuzz.EveryTargetRunsCleanForItsTime PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  # COST: started first, so that its clang build runs beside the other tests, not after them.
  set_tests_properties(Fuzz.EveryTargetRunsCleanForItsTime PROPERTIES LABELS fuzz TIMEOUT 900 COST 100000)
endif()
