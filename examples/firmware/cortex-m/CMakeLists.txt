# travkan on a Cortex-M: the exported feature extractor and TravKAN-Lite, built for a QEMU MPS2 board
# (or, with board/ adapted, a real one; README.md).
#   cmake -B build/an386 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi.cmake -DBOARD=an386 -DSCAN=/path/000000.bin
#   cmake --build build/an386 && cmake --build build/an386 --target run
cmake_minimum_required(VERSION 3.16)
project(travkan_cortex_m C ASM)

set(BOARD an386 CACHE STRING "QEMU MPS2 board: an386 (Cortex-M4F), an500 (Cortex-M7), an385 (Cortex-M3)")
set(TRAVKAN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../../generated CACHE PATH
    "folder of the exported travkan_features.{c,h} and travkan_lite.{c,h}")
set(SCAN ${CMAKE_CURRENT_SOURCE_DIR}/../../../../shared/data/semantickitti/sequences/00/velodyne/000000.bin
    CACHE FILEPATH "the scan to embed (SemanticKITTI .bin: float32 x, y, z, remission)")

if(BOARD STREQUAL "an386")
    set(CPU -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16)
elseif(BOARD STREQUAL "an500")
    set(CPU -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16)
elseif(BOARD STREQUAL "an385")
    set(CPU -mcpu=cortex-m3 -mthumb -mfloat-abi=soft)
else()
    message(FATAL_ERROR "BOARD=${BOARD}: choose an386, an500 or an385")
endif()
if(NOT EXISTS ${SCAN})
    message(FATAL_ERROR "SCAN=${SCAN}: no such file (pass -DSCAN=/path/to/a/velodyne.bin)")
endif()

add_executable(travkan
    src/main.c src/scan.S board/startup.c board/semihost.c board/systick.c
    ${TRAVKAN_DIR}/travkan_features.c ${TRAVKAN_DIR}/travkan_lite.c)
set_target_properties(travkan PROPERTIES SUFFIX ".elf")
target_include_directories(travkan PRIVATE board ${TRAVKAN_DIR})
# the flags of the parity guarantees: C99, no FP contraction, never -ffast-math
target_compile_options(travkan PRIVATE ${CPU} -O2 -ffp-contract=off -ffunction-sections -fdata-sections
    $<$<COMPILE_LANGUAGE:C>:-std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow>)
set_source_files_properties(src/scan.S PROPERTIES COMPILE_DEFINITIONS "SCAN_FILE=\"${SCAN}\"" OBJECT_DEPENDS ${SCAN})
target_link_options(travkan PRIVATE ${CPU} -nostartfiles --specs=nosys.specs -Wl,--gc-sections
    -T ${CMAKE_CURRENT_SOURCE_DIR}/board/mps2.ld -Wl,-Map=travkan.map)
target_link_libraries(travkan PRIVATE m)

add_custom_target(run
    COMMAND qemu-system-arm -M mps2-${BOARD} -nographic -monitor none -serial none
            -semihosting-config enable=on,target=native -icount shift=0 -kernel $<TARGET_FILE:travkan>
    DEPENDS travkan USES_TERMINAL)
