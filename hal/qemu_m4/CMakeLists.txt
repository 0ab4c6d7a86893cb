# QEMU mps2-an386 (Cortex-M4F) replay image: ibb-qemu.elf (IBB_TARGET=qemu-m4, toolchain
# cmake/arm-none-eabi.cmake, preset qemu-m4). The same firmware, drivers, host register models,
# replay semantics and output writers as ibb-sim, cross-compiled; see main.c and docs/performance.md.
set(IBB_QEMU_LD ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld)
set(IBB_QEMU_OUT ${CMAKE_BINARY_DIR})
# The full newlib, not newlib-nano: the shared writers print 64-bit integers (%lld), which nano's
# printf does not support. Only the runner's output formatting uses printf.
string(REPLACE "-specs=nano.specs" "" CMAKE_EXE_LINKER_FLAGS "${CMAKE_EXE_LINKER_FLAGS}")

add_executable(ibb-qemu.elf
  startup.c
  semihost.c
  syscalls.c
  main.c
  ${PROJECT_SOURCE_DIR}/host_sim/replay_feed.c
  ${PROJECT_SOURCE_DIR}/host_sim/writers.c
)
target_include_directories(ibb-qemu.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/host_sim)
target_link_libraries(ibb-qemu.elf PRIVATE ibb_firmware ibb_hal_host ibb_drivers ibb_hal_common m)
set_source_files_properties(startup.c PROPERTIES
  COMPILE_OPTIONS "-ffreestanding;-fno-tree-loop-distribute-patterns")
# Output formatting is double precision by nature (printf promotes), as in ibb-sim.
set_source_files_properties(main.c ${PROJECT_SOURCE_DIR}/host_sim/writers.c PROPERTIES
  COMPILE_OPTIONS "-Wno-double-promotion")
target_link_options(ibb-qemu.elf PRIVATE
  -T${IBB_QEMU_LD}
  -nostartfiles
  -Wl,-Map=${IBB_QEMU_OUT}/ibb-qemu.map
)
set_target_properties(ibb-qemu.elf PROPERTIES
  OUTPUT_NAME ibb-qemu
  SUFFIX .elf
  RUNTIME_OUTPUT_DIRECTORY ${IBB_QEMU_OUT}
  LINK_DEPENDS ${IBB_QEMU_LD}
)

# The ARM side of the libm comparison (tools/qemu/libm_cmp.c): newlib's float functions on the same
# arguments as the host's glibc (tools/ibb/bench_perf.py), and the project's firmware/util/ibb_math
# (which must give the same bits on both).
add_executable(ibb-qemu-libm.elf startup.c semihost.c syscalls.c ${PROJECT_SOURCE_DIR}/tools/qemu/libm_cmp.c
  ${PROJECT_SOURCE_DIR}/firmware/util/ibb_math.c)
target_include_directories(ibb-qemu-libm.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/firmware)
target_link_libraries(ibb-qemu-libm.elf PRIVATE ibb_hal_common m)
target_link_options(ibb-qemu-libm.elf PRIVATE -T${IBB_QEMU_LD} -nostartfiles)
set_target_properties(ibb-qemu-libm.elf PROPERTIES
  OUTPUT_NAME ibb-qemu-libm
  SUFFIX .elf
  RUNTIME_OUTPUT_DIRECTORY ${IBB_QEMU_OUT}
  LINK_DEPENDS ${IBB_QEMU_LD}
)

# The watchdog test image (wdt_test.c): the application on the host models with QEMU's CMSDK APB
# watchdog; its loop hangs on purpose after a crash pulse, so it exists in no other image. Run by
# the fault campaign (tools/ibb/faultcampaign.py, rows "watchdog: ...").
add_executable(ibb-qemu-wdt.elf startup.c semihost.c syscalls.c wdt_test.c)
target_include_directories(ibb-qemu-wdt.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ibb-qemu-wdt.elf PRIVATE ibb_firmware ibb_hal_host ibb_drivers ibb_hal_common m)
set_source_files_properties(wdt_test.c PROPERTIES COMPILE_OPTIONS "-Wno-double-promotion")
target_link_options(ibb-qemu-wdt.elf PRIVATE -T${IBB_QEMU_LD} -nostartfiles)
set_target_properties(ibb-qemu-wdt.elf PROPERTIES
  OUTPUT_NAME ibb-qemu-wdt
  SUFFIX .elf
  RUNTIME_OUTPUT_DIRECTORY ${IBB_QEMU_OUT}
  LINK_DEPENDS ${IBB_QEMU_LD}
)
