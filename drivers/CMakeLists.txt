# Chip drivers, written only against hal/include. Every .c file here is part of the library.
file(GLOB IBB_DRIVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(ibb_drivers STATIC ${IBB_DRIVER_SOURCES})
target_include_directories(ibb_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ibb_drivers PUBLIC ibb_hal_common)
