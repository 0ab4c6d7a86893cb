# Post-build step of ibb-firmware.elf (cmake -P). Inputs: ELF, NM, SIZE, OBJCOPY, OUT_DIR.
#  1. Fail (and delete the image) if the heap is linked: malloc/free/_sbrk and friends.
#  2. objcopy to .bin and .hex next to the ELF.
#  3. Print flash / SRAM / CCM use from the section table (lines start with "flash", "sram",
#     "ccm" so tools/test can grep them).
foreach(v ELF NM SIZE OBJCOPY)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "post_build.cmake: ${v} not set")
  endif()
endforeach()

get_filename_component(stem "${ELF}" NAME_WE)
get_filename_component(dir "${ELF}" DIRECTORY)
set(bin "${dir}/${stem}.bin")
set(hex "${dir}/${stem}.hex")

# 1. heap check
execute_process(COMMAND "${NM}" "${ELF}" OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "heap check: ${NM} failed on ${ELF}")
endif()
set(found "")
foreach(s malloc free calloc realloc _sbrk _sbrk_r _malloc_r _free_r _calloc_r _realloc_r
          __malloc_lock _malloc_trim_r)
  string(REGEX MATCH "(^|\n)[0-9a-fA-F]+ [TtWw] ${s}(\n|$)" m "${syms}")
  if(m)
    list(APPEND found "${s}")
  endif()
endforeach()
if(found)
  file(REMOVE "${ELF}" "${bin}" "${hex}")
  message(FATAL_ERROR "heap check FAILED: ${found} linked into ${stem}.elf (firmware must not use "
                      "the heap; see the .map file's cross references for who pulls them in). "
                      "The image was deleted.")
endif()
message("heap check: no malloc/free/_sbrk in ${stem}.elf")

# 2. images
execute_process(COMMAND "${OBJCOPY}" -O binary "${ELF}" "${bin}" RESULT_VARIABLE rc1)
execute_process(COMMAND "${OBJCOPY}" -O ihex "${ELF}" "${hex}" RESULT_VARIABLE rc2)
if(NOT rc1 EQUAL 0 OR NOT rc2 EQUAL 0)
  message(FATAL_ERROR "objcopy failed")
endif()

# 3. memory use
execute_process(COMMAND "${SIZE}" "${ELF}" OUTPUT_VARIABLE berkeley)
message("${berkeley}")
execute_process(COMMAND "${SIZE}" -A -d "${ELF}" OUTPUT_VARIABLE sysv)
string(REPLACE "\n" ";" lines "${sysv}")
set(flash 0)
set(sram 0)
set(ccm 0)
set(ccm_stack 0)
set(data 0)
foreach(line ${lines})
  if(line MATCHES "^([.A-Za-z0-9_]+)[ \t]+([0-9]+)[ \t]+([0-9]+)")
    set(name "${CMAKE_MATCH_1}")
    set(sz "${CMAKE_MATCH_2}")
    set(addr "${CMAKE_MATCH_3}")
    if(name STREQUAL ".init_array" OR sz EQUAL 0)
      continue()
    endif()
    if(addr GREATER_EQUAL 134217728 AND addr LESS 134445056)      # 0x08000000 .. 0x08037800
      math(EXPR flash "${flash} + ${sz}")
    elseif(addr GREATER_EQUAL 536870912 AND addr LESS 536911872)  # 0x20000000 .. 0x2000A000
      math(EXPR sram "${sram} + ${sz}")
      if(name STREQUAL ".data")
        set(data ${sz})  # its initial values are stored in flash too
      endif()
    elseif(addr GREATER_EQUAL 268435456 AND addr LESS 268443648)  # 0x10000000 .. 0x10002000
      math(EXPR ccm "${ccm} + ${sz}")
      if(name STREQUAL ".stack")
        set(ccm_stack ${sz})
      endif()
    endif()
  endif()
endforeach()
math(EXPR flash "${flash} + ${data}")
math(EXPR ccm_data "${ccm} - ${ccm_stack}")
math(EXPR ram_static "${sram} + ${ccm_data}")
set(flash_avail 227328)  # 222 KB program region (the key page and 32 KB of NV data not counted)
set(sram_avail 40960)
set(ccm_avail 8192)
foreach(r flash sram ccm)
  math(EXPR pct10 "(${${r}} * 1000) / ${${r}_avail}")
  math(EXPR pct_i "${pct10} / 10")
  math(EXPR pct_f "${pct10} % 10")
  set(${r}_pct "${pct_i}.${pct_f}")
endforeach()
message("flash: ${flash} / ${flash_avail} B (${flash_pct} %) program region; key page 2048 B at 0x08037800; 32768 B reserved for event records + calibration at 0x08038000")
message("sram:  ${sram} / ${sram_avail} B (${sram_pct} %) vector table copy + .data + .bss + .noinit (no heap)")
message("ccm:   ${ccm} / ${ccm_avail} B (${ccm_pct} %) = stack ${ccm_stack} B (stack_free on the console shows its high-water mark) + CPU-only data ${ccm_data} B")
message("ram_static: ${ram_static} B (SRAM ${sram} + CCM data ${ccm_data}; the stack not included)")

# 4. copies at the top of the build tree, if the image is elsewhere
if(DEFINED OUT_DIR AND NOT OUT_DIR STREQUAL dir)
  foreach(f "${ELF}" "${bin}" "${hex}" "${dir}/${stem}.map")
    if(EXISTS "${f}")
      file(COPY "${f}" DESTINATION "${OUT_DIR}")
    endif()
  endforeach()
endif()
