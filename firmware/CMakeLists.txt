# The firmware: the application (app/) and its algorithms, one folder per concern. Algorithms take
# numbers and return numbers; only app/ touches the HAL, and only through drivers/ and hal/include.
file(GLOB_RECURSE IBB_FW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(ibb_firmware STATIC ${IBB_FW_SOURCES})
target_include_directories(ibb_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(ibb_firmware PUBLIC IBB_FW_VERSION="${IBB_FW_VERSION}")
target_link_libraries(ibb_firmware PUBLIC ibb_drivers ibb_hal_common)
if(NOT IBB_TARGET STREQUAL "stm32f303")
  target_link_libraries(ibb_firmware PUBLIC m)
endif()
