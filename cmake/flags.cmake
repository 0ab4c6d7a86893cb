# Flags every target shares: warnings as errors, and the same float behaviour on host and target
# (no contraction into FMA, no -ffast-math), so host replay and the ARM build compute the same.
add_compile_options(
  -Wall -Wextra -Werror
  -ffp-contract=off
  -fno-common
  $<$<COMPILE_LANGUAGE:C>:-Wstrict-prototypes>
  $<$<COMPILE_LANGUAGE:C>:-Wmissing-prototypes>
  -Wshadow -Wdouble-promotion -Wformat=2 -Wundef
)

option(IBB_SANITIZE "Build with ASan + UBSan (host preset)" OFF)
if(IBB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

option(IBB_FUZZ "Build the libFuzzer targets in tests/fuzz (clang; the fuzz preset)" OFF)
if(IBB_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "IBB_FUZZ needs clang (cmake --preset fuzz sets it)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
