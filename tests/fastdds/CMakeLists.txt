# The Fast DDS simulated TurtleBot3 (tb3_fastdds.cpp) against Debian's Fast DDS 2.x:
# types generated from tb3.idl by fastddsgen at build time. Built by build.sh.
cmake_minimum_required(VERSION 3.16)
project(tb3_fastdds CXX)
set(CMAKE_CXX_STANDARD 14)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(fastcdr REQUIRED)
find_package(fastrtps 2 REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)

set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
add_custom_command(
  OUTPUT ${GEN}/tb3.cxx ${GEN}/tb3PubSubTypes.cxx
  COMMAND ${CMAKE_COMMAND} -E make_directory ${GEN}
  COMMAND ${FASTDDSGEN} -replace -d ${GEN} ${CMAKE_CURRENT_SOURCE_DIR}/tb3.idl
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tb3.idl
  COMMENT "fastddsgen tb3.idl")

add_executable(tb3_fastdds tb3_fastdds.cpp ${GEN}/tb3.cxx ${GEN}/tb3PubSubTypes.cxx)
target_include_directories(tb3_fastdds PRIVATE ${GEN})
target_compile_options(tb3_fastdds PRIVATE -Wall -Wextra)
target_link_libraries(tb3_fastdds fastrtps fastcdr)
