# ibb-sim: the x86 runner. It replays a native log through the host board (virtual buses and
# register models), so the real drivers and the unchanged firmware application run.
# Every host_sim/*.c is part of it: a new subcommand is a cmd_<name>.c plus one line in main.c.
file(GLOB IBB_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_executable(ibb-sim ${IBB_SIM_SOURCES})
target_compile_definitions(ibb-sim PRIVATE _POSIX_C_SOURCE=200809L)
target_link_libraries(ibb-sim PRIVATE ibb_firmware ibb_hal_host ibb_drivers m)
# Output formatting is double precision by nature (printf promotes); the firmware keeps the warning.
target_compile_options(ibb-sim PRIVATE -Wno-double-promotion)
