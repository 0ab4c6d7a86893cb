# libFuzzer targets (the `fuzz` preset: clang, -fsanitize=fuzzer + ASan + UBSan). Run them with
# tools/fuzz, which gives each a bounded time, its seed corpus and the regression inputs.
# Every library of the tree is instrumented (fuzzer-no-link, set in cmake/flags.cmake).
file(GLOB IBB_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.c)
foreach(src ${IBB_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ibb_firmware ibb_hal_host ibb_drivers m)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
if(TARGET fuzz_replay)
  target_sources(fuzz_replay PRIVATE ${CMAKE_SOURCE_DIR}/host_sim/replay_feed.c)
  target_include_directories(fuzz_replay PRIVATE ${CMAKE_SOURCE_DIR}/host_sim)
endif()
