# agat-fw: the Linux build of the firmware (SocketCAN). The node and the
# control step are the core's; the scenario file is read with the
# simulator's parser (host edge), the log with the SIL's format.
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
add_executable(agat-fw agat_fw.cpp)
target_include_directories(agat-fw PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(agat-fw PRIVATE agat_sim agat_hal_socketcan agat_hal_posix CLI11::CLI11 Threads::Threads)
target_compile_options(agat-fw PRIVATE -Wall -Wextra -Werror -Wno-mismatched-new-delete)
if(AGAT_SANITIZE)
  target_compile_definitions(agat-fw PRIVATE AGAT_SANITIZE)
endif()
