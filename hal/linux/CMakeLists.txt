# hal/linux: the Linux-board HAL.
#
# ibb_hal_linux_portable (termios UART, file-backed flash, CLOCK_MONOTONIC clock) needs only libc, so
# it is built for IBB_TARGET=host too, where tests/unit/linux_termios_test.cpp runs it against a
# pseudo-terminal. The bus and GPIO parts (i2c-dev, spidev, libgpiod) and the ibb-linux program are
# built for IBB_TARGET=linux only.
add_library(ibb_hal_linux_portable STATIC
  linux_uart.c
  linux_flash.c
  linux_clock.c
  linux_key.c
)
target_include_directories(ibb_hal_linux_portable PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ibb_hal_linux_portable PUBLIC ibb_hal_common ibb_key_slot)

if(IBB_TARGET STREQUAL "linux")
  find_package(PkgConfig QUIET)
  if(NOT PKG_CONFIG_FOUND)
    message(FATAL_ERROR "hal/linux: pkg-config not found; install the Debian packages pkg-config and libgpiod-dev")
  endif()
  pkg_check_modules(LIBGPIOD QUIET IMPORTED_TARGET libgpiod)
  if(NOT LIBGPIOD_FOUND)
    message(FATAL_ERROR "hal/linux: libgpiod (v1 API, 1.6) not found by pkg-config; install the Debian package libgpiod-dev")
  endif()
  if(LIBGPIOD_VERSION VERSION_GREATER_EQUAL "2.0")
    message(FATAL_ERROR "hal/linux: libgpiod ${LIBGPIOD_VERSION} has the v2 API; this code uses the v1 API (Debian bookworm's libgpiod-dev 1.6)")
  endif()
  include(CheckIncludeFile)
  check_include_file(linux/i2c-dev.h IBB_HAVE_I2C_DEV_H)
  check_include_file(linux/spi/spidev.h IBB_HAVE_SPIDEV_H)
  if(NOT IBB_HAVE_I2C_DEV_H OR NOT IBB_HAVE_SPIDEV_H)
    message(FATAL_ERROR "hal/linux: linux/i2c-dev.h or linux/spi/spidev.h missing; install the Debian package linux-libc-dev")
  endif()

  add_library(ibb_hal_linux STATIC
    linux_i2c.c
    linux_spi.c
    linux_gpio.c
  )
  target_include_directories(ibb_hal_linux PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(ibb_hal_linux PUBLIC ibb_hal_linux_portable PkgConfig::LIBGPIOD)

  # The program: build/linux/hal/linux/ibb-linux with the linux preset.
  add_executable(ibb-linux main.c)
  target_link_libraries(ibb-linux PRIVATE ibb_firmware ibb_drivers ibb_hal_linux)
endif()

if(IBB_TARGET STREQUAL "linux")
  # Bench stand-in for the buses (LD_PRELOAD), to run ibb-linux without the chips: see
  # hal/linux/bench/run.sh and docs/bringup.md.
  add_library(ibb_fakebus MODULE bench/fakebus.c)
  target_link_libraries(ibb_fakebus PRIVATE ${CMAKE_DL_LIBS})
  target_include_directories(ibb_fakebus PRIVATE ${LIBGPIOD_INCLUDE_DIRS}) # declarations only, not linked
  set_target_properties(ibb_fakebus PROPERTIES PREFIX "lib" OUTPUT_NAME "ibb_fakebus" C_EXTENSIONS OFF)
endif()
