# Hardware abstraction layer: the CAN port and clock interfaces and their
# backends. Built so far: the in-process bus. SocketCAN and STM32F4 come with
# the rest of issue #4.
add_library(agat_hal INTERFACE)
target_include_directories(agat_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(agat_hal INTERFACE agat_core)

add_library(agat_hal_inproc STATIC inproc/inproc_bus.cpp)
target_include_directories(agat_hal_inproc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/inproc)
target_link_libraries(agat_hal_inproc PUBLIC agat_hal)
# Host-only (tests, simulation): the firmware's warnings and no exceptions,
# but RTTI stays on so that UBSan's vptr check links in the asan preset.
target_compile_options(agat_hal_inproc PRIVATE ${AGAT_FIRMWARE_WARNINGS} -fno-exceptions)

# SocketCAN (Linux hosts). Compiles everywhere Linux headers exist; the
# kernel needs CAN support at run time (the vcan tests run in a VM if not).
add_library(agat_hal_socketcan STATIC socketcan/socketcan_port.cpp)
target_include_directories(agat_hal_socketcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/socketcan)
target_link_libraries(agat_hal_socketcan PUBLIC agat_hal)
target_compile_options(agat_hal_socketcan PRIVATE ${AGAT_FIRMWARE_WARNINGS} -fno-exceptions)
