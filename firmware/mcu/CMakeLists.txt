# The MCU images: STM32F405 (Cortex-M4F). Cross build only
# (firmware/CMakeLists.txt adds this directory when CMAKE_CROSSCOMPILING);
# CPU flags come from toolchains/platform-cortex-m4f.cmake.

# Board runtime: vector table and start-up, semihosting console, the malloc
# trap. An OBJECT library, so the vector table and the __wrap_ functions are
# always linked in (a static archive would drop unreferenced members).
add_library(agat_mcu_runtime OBJECT
  startup_stm32f405.cpp
  semihosting.cpp
  malloc_trap.cpp)
target_compile_options(agat_mcu_runtime PRIVATE ${AGAT_FIRMWARE_WARNINGS})
target_compile_definitions(agat_mcu_runtime PUBLIC EIGEN_NO_MALLOC)
target_include_directories(agat_mcu_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

set(AGAT_MCU_LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/stm32f405.ld)

# Every entry point into the heap is redirected to a trap (malloc_trap.cpp).
set(AGAT_MCU_WRAPPED_ALLOC malloc calloc realloc free memalign
    _malloc_r _calloc_r _realloc_r _free_r _memalign_r)
set(AGAT_MCU_WRAP_OPTIONS)
foreach(fn IN LISTS AGAT_MCU_WRAPPED_ALLOC)
  list(APPEND AGAT_MCU_WRAP_OPTIONS "LINKER:--wrap=${fn}")
endforeach()

# agat_mcu_image(<name> <sources>...): <name>.elf with a map file, the
# firmware warnings as errors, a raw .bin for flashing and a size report.
function(agat_mcu_image name)
  add_executable(${name} ${ARGN})
  set_target_properties(${name} PROPERTIES SUFFIX .elf LINK_DEPENDS ${AGAT_MCU_LINKER_SCRIPT})
  target_link_libraries(${name} PRIVATE agat_mcu_runtime agat_core)
  target_compile_options(${name} PRIVATE ${AGAT_FIRMWARE_WARNINGS})
  target_link_options(${name} PRIVATE
    -nostartfiles
    -T${AGAT_MCU_LINKER_SCRIPT}
    "LINKER:-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map"
    "LINKER:--print-memory-usage"
    ${AGAT_MCU_WRAP_OPTIONS})
  add_custom_command(TARGET ${name} POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:${name}> ${CMAKE_CURRENT_BINARY_DIR}/${name}.bin
    COMMAND ${CMAKE_SIZE} $<TARGET_FILE:${name}>
    VERBATIM)
  # The core's full instantiation is built (and its warnings checked) with
  # every image.
  add_dependencies(${name} agat_core_check)
endfunction()

agat_mcu_image(agat-pil-smoke pil_smoke.cpp)

# A call to malloc must trap: run by the host PIL tests, expects "trap: malloc".
# A test fixture, not firmware: its source (the one deliberate heap call) lives
# with the PIL tests.
agat_mcu_image(agat-malloc-trap ${PROJECT_SOURCE_DIR}/tests/pil/mcu/malloc_trap_check.cpp)

# The boot order (reset cause, the IWDG) and the supervisor in float: run by
# the host PIL check tests/pil/pil_watchdog_check.cpp under QEMU.
agat_mcu_image(agat-watchdog-boot watchdog_boot.cpp)
