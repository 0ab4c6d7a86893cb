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
  main.c
)
target_include_directories(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ibb-firmware.elf PRIVATE ibb_firmware ibb_drivers ibb_key_slot ibb_hal_common m)
target_compile_options(ibb-firmware.elf PRIVATE -Wpedantic)
# The image's own small C-library and compiler-runtime functions: objects of the executable, linked
# before libc/libgcc, so the larger library versions are not pulled in. Each file is compiled with
# the options given (-fno-builtin: gcc must not see a loop as the function it implements and call
# itself; -fno-lto where the code generator emits the calls after LTO, which would drop them unused)
# and the definition that gives its functions the library names (the host tests include the files
# without it and call them by their own names).
function(ibb_image_lib_source file define options)
  target_sources(ibb-firmware.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/${file})
  set_source_files_properties(${file} PROPERTIES COMPILE_OPTIONS "${options}" COMPILE_DEFINITIONS ${define})
endfunction()
set(IBB_FREESTANDING_NOLTO "-fno-builtin;-ffreestanding;-fno-tree-loop-distribute-patterns;-fno-lto")
# strcmp (newlib-nano's is its 732-byte speed version)
ibb_image_lib_source(strcmp_small.c IBB_STRCMP_SMALL_IS_STRCMP "-fno-builtin;-ffreestanding")
# strlen, strchr, strcpy, strncmp
ibb_image_lib_source(string_small.c IBB_STRING_SMALL_IS_LIBC "${IBB_FREESTANDING_NOLTO}")
# 64-bit integer -> float (libgcc's soft-float add/subtract object, where its versions live: 540 B)
ibb_image_lib_source(int64_to_float.c IBB_INT64_TO_FLOAT_IS_AEABI "-fno-lto")
# 64-bit division (libgcc's: 912 B)
ibb_image_lib_source(int64_div.c IBB_INT64_DIV_IS_AEABI "-fno-lto")
# double sqrt (libm's with its errno wrapper: 524 B)
ibb_image_lib_source(sqrt_small.c IBB_SQRT_SMALL_IS_SQRT "-fno-builtin;-fno-lto")
# fminf, fmaxf, floorf and memcmp (libm's: 420 B)
ibb_image_lib_source(libm_small.c IBB_LIBM_SMALL_IS_LIBM "${IBB_FREESTANDING_NOLTO}")
# memcpy and memset (newlib-nano's: 470 B)
ibb_image_lib_source(mem_small.c IBB_MEM_SMALL_IS_LIBC "${IBB_FREESTANDING_NOLTO}")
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
