# The HAL interface (hal/include) and the common code every board links.
add_library(ibb_hal_iface INTERFACE)
target_include_directories(ibb_hal_iface INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

add_library(ibb_hal_common STATIC err.c)
target_link_libraries(ibb_hal_common PUBLIC ibb_hal_iface)

# The write-once device-key slot (one flash page, any hal_flash_t) and the small strcmp: portable C,
# built for every target; the STM32F303 image uses the slot on its key page and the strcmp as its
# strcmp, the host tests run both (tests/unit/key_slot_test.cpp, through ibb_hal_linux_portable
# which links this library).
add_library(ibb_key_slot STATIC stm32f303/key_slot.c stm32f303/strcmp_small.c)
target_include_directories(ibb_key_slot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/stm32f303/include)
target_link_libraries(ibb_key_slot PUBLIC ibb_hal_common)

# The board for this build. Each board folder owns its CMakeLists.txt.
# The host build also compiles hal/linux's portable parts (termios, file I/O) so tests can run them
# against a pseudo-terminal.
if(IBB_TARGET STREQUAL "host")
  add_subdirectory(host)
  add_subdirectory(linux)
elseif(IBB_TARGET STREQUAL "stm32f303")
  add_subdirectory(stm32f303)
elseif(IBB_TARGET STREQUAL "linux")
  add_subdirectory(linux)
elseif(IBB_TARGET STREQUAL "qemu-m4")
  add_subdirectory(host)     # the same register models as ibb-sim, cross-compiled
  add_subdirectory(qemu_m4)
else()
  message(FATAL_ERROR "unknown IBB_TARGET '${IBB_TARGET}' (host, stm32f303, linux, qemu-m4)")
endif()
