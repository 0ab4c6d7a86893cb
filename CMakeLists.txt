cmake_minimum_required(VERSION 3.20)

# IBB_TARGET selects the board: host (simulation + tests), stm32f303 (bare metal), linux (libgpiod board).
set(IBB_TARGET "host" CACHE STRING "Build target: host, stm32f303, linux, qemu-m4")
set_property(CACHE IBB_TARGET PROPERTY STRINGS host stm32f303 linux qemu-m4)

# qemu-m4: the replay bench cross-compiled for QEMU mps2-an386 (hal/qemu_m4, docs/performance.md).
if(IBB_TARGET STREQUAL "stm32f303" OR IBB_TARGET STREQUAL "qemu-m4")
  project(ibb VERSION 0.1.0 LANGUAGES C ASM)
else()
  project(ibb VERSION 0.1.0 LANGUAGES C CXX)
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(cmake/flags.cmake)

set(IBB_FW_VERSION "${PROJECT_VERSION}")

# Pieces shared by every target.
add_subdirectory(hal)        # interface + common, and the board implementation for IBB_TARGET
add_subdirectory(drivers)
add_subdirectory(firmware)
# ARM images: LTO of the project's libraries (cmake/flags.cmake; a no-op on other targets).
ibb_arm_lto(ibb_firmware ibb_drivers ibb_hal_common ibb_key_slot ibb_hal_host ibb-firmware.elf)

if(IBB_TARGET STREQUAL "host")
  add_subdirectory(host_sim)
  if(IBB_FUZZ)
    add_subdirectory(tests/fuzz)
  endif()
  option(IBB_BUILD_TESTS "Build the GoogleTest suite" ON)
  if(IBB_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
  endif()
endif()
