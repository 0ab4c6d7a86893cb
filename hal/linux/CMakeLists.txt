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
)
target_include_directories(ibb_hal_linux_portable PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ibb_hal_linux_portable PUBLIC ibb_hal_common)
