# ibb-sim: the x86 runner. It replays a native log through the host board (virtual buses and
# register models), so the real drivers and the unchanged firmware application run.
add_executable(ibb-sim main.c replay.c writers.c)
target_compile_definitions(ibb-sim PRIVATE _POSIX_C_SOURCE=200809L)
target_link_libraries(ibb-sim PRIVATE ibb_firmware ibb_hal_host ibb_drivers m)
# Output formatting is double precision by nature (printf promotes); the firmware keeps the warning.
target_compile_options(ibb-sim PRIVATE -Wno-double-promotion)
