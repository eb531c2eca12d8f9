# Fuzz targets of tests/fuzz (included by the top-level CMakeLists.txt).
#
#   CIQR_FUZZ=ON (clang):  fuzz_<target>, libFuzzer binaries for `make fuzz`
#                          (tools/fuzz.py runs them).
#   CIQR_TESTS=ON (gcc):   fuzz_replay_<target>, the same harness with
#                          replay_main.c, run by ctest over corpus/<target>
#                          and regressions/<target> (under ASan/UBSan when
#                          CIQR_SANITIZE=ON): no clang needed.
#
# A target is built only when every module it needs is in the build.
if(CIQR_FUZZ)
    enable_language(CXX)
    set(CMAKE_CXX_STANDARD 17)
endif()
set(CIQR_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz)
set(CIQR_FUZZ_TARGETS link_frame link_msg dxl store qtable params ctrl)
set(_fuzz_needs_link_frame link)
set(_fuzz_needs_link_msg link)
set(_fuzz_needs_dxl dxl)
set(_fuzz_needs_store store norflash)
set(_fuzz_needs_qtable qlearn)
set(_fuzz_needs_params params ctrl)
set(_fuzz_needs_ctrl ctrl)

function(ciqr_fuzz_add name kind)
    foreach(mod ${_fuzz_needs_${name}})
        list(FIND CIQR_ENABLED_MODULES ${mod} _idx)
        if(_idx EQUAL -1)
            return()
        endif()
    endforeach()
    file(GLOB _srcs ${CIQR_FUZZ_DIR}/fuzz_${name}.c ${CIQR_FUZZ_DIR}/fuzz_${name}.cpp)
    if("ctrl" IN_LIST _fuzz_needs_${name})
        # ctrl calls hal_*: the in-memory port of the ctrl unit tests.
        list(APPEND _srcs ${CMAKE_CURRENT_SOURCE_DIR}/tests/c/support/ctrl_test_port.cpp)
    endif()
    if(kind STREQUAL "replay")
        set(exe fuzz_replay_${name})
        list(APPEND _srcs ${CIQR_FUZZ_DIR}/replay_main.c)
    else()
        set(exe fuzz_${name})
    endif()
    add_executable(${exe} ${_srcs})
    target_include_directories(${exe} PRIVATE ${CIQR_INCLUDE_DIRS} ${CIQR_FUZZ_DIR}
        ${CMAKE_CURRENT_SOURCE_DIR}/tests/c/support)
    target_compile_options(${exe} PRIVATE -Wall -Wextra -Werror)
    target_link_libraries(${exe} PRIVATE "-Wl,--start-group")
    foreach(mod ${CIQR_ENABLED_MODULES})
        target_link_libraries(${exe} PRIVATE ciqr_${mod})
    endforeach()
    target_link_libraries(${exe} PRIVATE "-Wl,--end-group" m)
    if(kind STREQUAL "libfuzzer")
        target_compile_options(${exe} PRIVATE -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer
            -fsanitize-coverage-ignorelist=${CIQR_FUZZ_DIR}/coverage_ignore.txt)
        target_link_options(${exe} PRIVATE -fsanitize=fuzzer,address,undefined)
        return()
    endif()
    if(CIQR_SANITIZE)
        target_compile_options(${exe} PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all
            -fno-omit-frame-pointer)
        target_link_options(${exe} PRIVATE -fsanitize=address,undefined)
    endif()
    set(_dirs "")
    foreach(sub corpus regressions)
        if(IS_DIRECTORY ${CIQR_FUZZ_DIR}/${sub}/${name})
            list(APPEND _dirs ${CIQR_FUZZ_DIR}/${sub}/${name})
        endif()
    endforeach()
    if(_dirs)
        add_test(NAME fuzz_replay.${name} COMMAND ${exe} ${_dirs})
    endif()
endfunction()

foreach(t ${CIQR_FUZZ_TARGETS})
    if(CIQR_FUZZ)
        ciqr_fuzz_add(${t} libfuzzer)
    elseif(CIQR_TESTS)
        ciqr_fuzz_add(${t} replay)
    endif()
endforeach()
