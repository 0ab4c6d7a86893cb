# GoogleTest suite: one executable per tests/unit/*_test.cpp, discovered by CTest.
# Eigen (header-only) is available to every test for host-side reference models.
find_package(GTest REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
include(GoogleTest)

get_filename_component(IBB_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" ABSOLUTE)

file(GLOB IBB_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*_test.cpp)
foreach(src ${IBB_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ibb_firmware ibb_hal_host ibb_drivers GTest::gtest_main Eigen3::Eigen)
  if(TARGET ibb_hal_linux_portable)
    target_link_libraries(${name} PRIVATE ibb_hal_linux_portable)
  endif()
  # Tests read ../shared when it is there (IBB_SHARED_DIR) and skip cleanly when it is not.
  target_compile_definitions(${name} PRIVATE IBB_SHARED_DIR="${IBB_SHARED_DIR}" IBB_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
