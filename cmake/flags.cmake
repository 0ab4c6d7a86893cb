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

# ARM images (stm32f303, qemu-m4): code size. Link-time optimisation of the project's own libraries
# (firmware, drivers, HAL common and models, the key slot) and of the board's sources: cross-module
# inlining and dead-code removal, measured -2.9 KB of flash (docs/performance.md). The float
# semantics do not change (no -ffast-math; -ffp-contract=off above holds at link time too).
# No -fconserve-stack: it kept inlining from growing frames (static stack bound 2,488 B with it) but
# cost 616 B of flash; without it the bound is 3,176 B, inside the 4,096 B target and the 6,656 B
# stack region (measured 2026-12-14, docs/performance.md).
# IBB_ARM_SIZE_FLAGS(_LIB): gcc -Os passes that cost flash here, off: instruction scheduling after
# register allocation, block reordering, if-conversion, sibling-call optimisation, partial inlining,
# loop-invariant motion (RTL and tree), jump threading (and dominator opts, which thread too). None
# changes a float result (the QEMU image stays bit-equal to the host). Measured together on the
# stm32f303 image (./tools/bench perf --quick, 2026-12-14): flash -2,872 B; instructions per epoch
# mean 10,691 -> 10,969, max 66,384 -> 69,023; static stack bound 3,176 -> 3,104 B. Then caller-saves,
# phi-opt and loop-IV canonicalisation: -360 B more, instructions mean 11,131, max 69,491. Then tail
# merging and IPA scalar replacement of aggregates off, IPA points-to analysis on: -200 B more
# (102,872 -> 102,672 B, 2026-12-14; one of the three alone: -104, -56, -32 B). Tried and
# not taken (flash larger or equal): -fno-inline*, -fno-ipa-cp, -fno-ivopts, -fno-gcse,
# -fno-crossjumping, -fno-tree-vrp, -fno-tree-ch, -fno-store-merging, -fno-ipa-ra, -fshort-enums.
# Then scalar-evolution constant propagation off and -mno-unaligned-access (gcc emits no unaligned
# word accesses, which the Cortex-M4 allows; measured smaller here, -24 B each): -48 B together (98,932 -> 98,884 B, 2026-12-14, from a sweep of ~110 single
# flags on the image, the others larger or equal, among them -fno-ipa-icf +184, -fno-peephole2 +424,
# -fno-split-wide-types +952, -fno-tree-pre/-fno-tree-vectorize/-fno-shrink-wrap/-fno-ree/-fno-web
# equal). Then the inliner's cost of a call's own instructions 1 instead of 2
# (--param=uninlined-function-insns=1: -32 B, 98,196 -> 98,164 B; 0 and 2 equal, 3 +40 B; the other
# inliner limits tried change nothing at -Os, max-inline-insns-size=5 +2.4 KB).
# -fno-math-errno: sqrtf becomes one vsqrt.f32 instead of a call that also sets errno (nothing reads
# errno); results are the same correctly rounded values. -g: debug information only (no change to
# the code), so tools/ibb/bench_perf.py can name the source file of each function after LTO.
# -Os (MinSizeRel) for all code: -O2 on the hot path (nav, app, util, drivers) cost +5.5 KB of flash
# and gave more instructions per epoch, not fewer (docs/performance.md).
if(IBB_TARGET STREQUAL "stm32f303" OR IBB_TARGET STREQUAL "qemu-m4")
  set(IBB_ARM_SIZE_FLAGS -fno-schedule-insns2 -fno-reorder-blocks -fno-if-conversion -fno-optimize-sibling-calls
      -fno-partial-inlining -fno-move-loop-invariants -fno-tree-loop-im -fno-caller-saves -fno-ssa-phiopt
      -fno-tree-loop-ivcanon -fno-tree-tail-merge -fno-ipa-sra -fipa-pta -fno-tree-scev-cprop -mno-unaligned-access --param=uninlined-function-insns=1)
  # Jump threading off only for the project's libraries and the board image (ibb_arm_lto below):
  # without it gcc 12 warns about a maybe-uninitialised variable in hal/qemu_m4/main.c.
  set(IBB_ARM_SIZE_FLAGS_LIB -fno-thread-jumps -fno-tree-dominator-opts)
  option(IBB_LTO "Link-time optimisation of the ARM images" ON)
  add_compile_options(-fno-math-errno -g ${IBB_ARM_SIZE_FLAGS})
  add_link_options(${IBB_ARM_SIZE_FLAGS})
  if(IBB_LTO)
    # one LTO partition: the whole program optimised as one unit (-120 B of flash, 2026-12-14)
    add_link_options(-flto-partition=one)
  endif()
  function(ibb_arm_lto)
    foreach(t ${ARGN})
      if(TARGET ${t})
        target_compile_options(${t} PRIVATE ${IBB_ARM_SIZE_FLAGS_LIB})
        get_target_property(type ${t} TYPE)
        if(type STREQUAL "EXECUTABLE")
          target_link_options(${t} PRIVATE ${IBB_ARM_SIZE_FLAGS_LIB})
        endif()
        if(IBB_LTO)
          set_property(TARGET ${t} PROPERTY INTERPROCEDURAL_OPTIMIZATION ON)
        endif()
      endif()
    endforeach()
  endfunction()
else()
  function(ibb_arm_lto)
  endfunction()
endif()
