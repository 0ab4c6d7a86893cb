# Host (simulation) board: virtual buses with register models of the LSM303DLHC and L3GD20, a
# virtual UART, clock and RAM flash. Tests and ibb-sim link it; the real drivers run on top of it.
add_library(ibb_hal_host STATIC host_board.c)
target_include_directories(ibb_hal_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ibb_hal_host PUBLIC ibb_hal_common)
if(NOT IBB_TARGET STREQUAL "stm32f303")
  target_link_libraries(ibb_hal_host PUBLIC m)
endif()
