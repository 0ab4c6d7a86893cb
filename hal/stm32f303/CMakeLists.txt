# STM32F303 bare-metal board and the firmware image (IBB_TARGET=stm32f303, toolchain
# cmake/arm-none-eabi.cmake). Output at the top of the build tree (build/stm32f303/ with the
# preset): ibb-firmware.elf, .bin, .hex, .map. docs/flashing.md describes all of it.

set(IBB_STM32_LD ${CMAKE_CURRENT_SOURCE_DIR}/stm32f303.ld)
set(IBB_FW_OUT ${CMAKE_BINARY_DIR})

# Board sources go straight into the executable, not into a static library: the interrupt
# handlers override weak aliases in startup.c, and an archive member that nothing else
# references would not be pulled in, leaving the weak default in the vector table.
add_executable(ibb-firmware.elf
  startup.c
  system.c
  timer.c
  gpio.c
  i2c.c
  spi.c
  uart.c
  flash.c
  entropy.c
  board.c
  fmt.c
  main.c
)
target_include_directories(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ibb-firmware.elf PRIVATE ibb_firmware ibb_drivers ibb_key_slot ibb_hal_common m)
target_compile_options(ibb-firmware.elf PRIVATE -Wpedantic)
# The small strcmp is the image's strcmp (strcmp_small.c): an object of the executable, linked
# before libc, so newlib's 732-byte version is not pulled in. -fno-builtin: gcc must not see the
# loop as strcmp and call itself.
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/strcmp_small.c)
set_source_files_properties(strcmp_small.c PROPERTIES COMPILE_OPTIONS "-fno-builtin;-ffreestanding"
                            COMPILE_DEFINITIONS IBB_STRCMP_SMALL_IS_STRCMP)
# The image's strlen, strchr, strcpy and strncmp (string_small.c), as strcmp above; -fno-lto as
# int64_to_float.c below (gcc may emit calls to them after LTO).
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/string_small.c)
set_source_files_properties(string_small.c PROPERTIES
  COMPILE_OPTIONS "-fno-builtin;-ffreestanding;-fno-tree-loop-distribute-patterns;-fno-lto"
  COMPILE_DEFINITIONS IBB_STRING_SMALL_IS_LIBC)
# The image's 64-bit integer -> float helpers (int64_to_float.c): objects of the executable, so
# libgcc's soft-float add/subtract object (540 B, where its versions live) is not pulled in. -fno-lto:
# the calls to them are made by the code generator after LTO, which would drop them unused.
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/int64_to_float.c)
set_source_files_properties(int64_to_float.c PROPERTIES COMPILE_OPTIONS "-fno-lto"
                            COMPILE_DEFINITIONS IBB_INT64_TO_FLOAT_IS_AEABI)
# The image's 64-bit division helpers (int64_div.c), for the same reason (libgcc's: 912 B).
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/int64_div.c)
set_source_files_properties(int64_div.c PROPERTIES COMPILE_OPTIONS "-fno-lto"
                            COMPILE_DEFINITIONS IBB_INT64_DIV_IS_AEABI)
# The image's double sqrt (sqrt_small.c), as strcmp above (libm's with its errno wrapper: 524 B).
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/sqrt_small.c)
set_source_files_properties(sqrt_small.c PROPERTIES COMPILE_OPTIONS "-fno-builtin;-fno-lto"
                            COMPILE_DEFINITIONS IBB_SQRT_SMALL_IS_SQRT)
# The image's fminf, fmaxf, floorf and memcmp (libm_small.c), as strcmp above (libm's: 420 B).
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/libm_small.c)
set_source_files_properties(libm_small.c PROPERTIES
  COMPILE_OPTIONS "-fno-builtin;-ffreestanding;-fno-tree-loop-distribute-patterns;-fno-lto"
  COMPILE_DEFINITIONS IBB_LIBM_SMALL_IS_LIBM)
# The image's memcpy and memset (mem_small.c), as strcmp above (newlib-nano's: 470 B).
target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/mem_small.c)
set_source_files_properties(mem_small.c PROPERTIES
  COMPILE_OPTIONS "-fno-builtin;-ffreestanding;-fno-tree-loop-distribute-patterns;-fno-lto"
  COMPILE_DEFINITIONS IBB_MEM_SMALL_IS_LIBC)
# gcc would turn the .data copy / .bss zero loops into memcpy/memset calls otherwise.
# -fno-lto: the reset code stays a plain object (LTO would merge main() into Reset_Handler; the
# copy and zero loops must stay loops and run before anything else).
set_source_files_properties(startup.c PROPERTIES
  COMPILE_OPTIONS "-ffreestanding;-fno-tree-loop-distribute-patterns;-fno-lto")
target_link_options(ibb-firmware.elf PRIVATE
  -T${IBB_STM32_LD}
  -nostartfiles
  -Wl,-Map=${IBB_FW_OUT}/ibb-firmware.map
  -Wl,--cref
  -Wl,--print-memory-usage
  -Wl,--sort-section=alignment   # less padding between input sections (-124 B measured)
)
set_target_properties(ibb-firmware.elf PROPERTIES
  OUTPUT_NAME ibb-firmware
  SUFFIX .elf
  RUNTIME_OUTPUT_DIRECTORY ${IBB_FW_OUT}
  LINK_DEPENDS ${IBB_STM32_LD}
)
add_custom_command(TARGET ibb-firmware.elf POST_BUILD
  COMMAND ${CMAKE_COMMAND}
          -DELF=$<TARGET_FILE:ibb-firmware.elf>
          -DNM=${CMAKE_NM}
          -DSIZE=${CMAKE_SIZE}
          -DOBJCOPY=${CMAKE_OBJCOPY}
          -DOUT_DIR=${IBB_FW_OUT}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/post_build.cmake
  BYPRODUCTS ${IBB_FW_OUT}/ibb-firmware.bin ${IBB_FW_OUT}/ibb-firmware.hex
  COMMENT "ibb-firmware: heap check, .bin/.hex, memory use"
  VERBATIM
)

# Flashing (not built by default). Both need a board on USB; see docs/flashing.md.
find_program(IBB_OPENOCD openocd)
find_program(IBB_STFLASH st-flash)
if(IBB_OPENOCD)
  add_custom_target(flash-openocd
    COMMAND ${IBB_OPENOCD} -f board/stm32f3discovery.cfg
            -c "program $<TARGET_FILE:ibb-firmware.elf> verify reset exit"
    DEPENDS ibb-firmware.elf
    USES_TERMINAL VERBATIM)
else()
  add_custom_target(flash-openocd
    COMMAND ${CMAKE_COMMAND} -E echo "flash-openocd: openocd not found (Debian: apt install openocd)"
    COMMAND ${CMAKE_COMMAND} -E false
    VERBATIM)
endif()
if(IBB_STFLASH)
  add_custom_target(flash-stlink
    COMMAND ${IBB_STFLASH} --reset write ${IBB_FW_OUT}/ibb-firmware.bin 0x08000000
    DEPENDS ibb-firmware.elf
    USES_TERMINAL VERBATIM)
else()
  add_custom_target(flash-stlink
    COMMAND ${CMAKE_COMMAND} -E echo "flash-stlink: st-flash not found (Debian: apt install stlink-tools)"
    COMMAND ${CMAKE_COMMAND} -E false
    VERBATIM)
endif()
