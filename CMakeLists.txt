# Generates the LCM message bindings from lcmtypes/*.lcm (Python into the wheel as
# `dirac_msgs`; C, C++ and Java for robot firmware and lcm-spy) and checks that every
# binding compiles. Driven by scikit-build-core (pyproject.toml).
cmake_minimum_required(VERSION 3.18)
project(dirac_msgs LANGUAGES C)

find_package(lcm CONFIG REQUIRED)  # the lcm wheel: site-packages/lib/lcm/cmake
include(${LCM_USE_FILE})           # lcmUtilities: lcm_wrap_types

# lcm_wrap_types reads the .lcm files at configure time: re-glob on every build and
# re-configure whenever a type file changes, so a new or edited type is never missed.
file(GLOB LCM_TYPES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lcmtypes/*.lcm)
list(SORT LCM_TYPES)
if(NOT LCM_TYPES)
  message(FATAL_ERROR "no lcmtypes/*.lcm found")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${LCM_TYPES})

set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${GEN})
lcm_wrap_types(
  DESTINATION ${GEN}
  PYTHON_SOURCES PY_FILES
  C_HEADERS C_HEADER_FILES C_SOURCES C_SOURCE_FILES
  CPP_HEADERS CPP_HEADER_FILES
  JAVA_SOURCES JAVA_FILES
  ${LCM_TYPES})

# Python: the top-level package `dirac_msgs` of the wheel.
add_custom_target(dirac_msgs_python ALL DEPENDS ${PY_FILES})
install(FILES ${PY_FILES} DESTINATION dirac_msgs)

# C: a static library, so every generated .c must compile.
add_library(dirac_msgs_c STATIC ${C_SOURCE_FILES})
target_include_directories(dirac_msgs_c PUBLIC ${GEN})
target_link_libraries(dirac_msgs_c PUBLIC lcm)
install(FILES ${C_HEADER_FILES} DESTINATION dirac_msgs/include)
install(FILES ${C_SOURCE_FILES} DESTINATION dirac_msgs/src)

# C++: headers only; a tiny program includes every .hpp and round-trips each type.
install(FILES ${CPP_HEADER_FILES} DESTINATION dirac_msgs/include/dirac_msgs)
include(CheckLanguage)
check_language(CXX)
if(CMAKE_CXX_COMPILER)
  enable_language(CXX)
  set(CHECK_CPP ${CMAKE_CURRENT_BINARY_DIR}/check_cpp_types.cpp)
  set(_inc "")
  set(_body "")
  foreach(_h ${CPP_HEADER_FILES})
    get_filename_component(_t ${_h} NAME_WE)
    string(APPEND _inc "#include \"dirac_msgs/${_t}.hpp\"\n")
    string(APPEND _body "  ok &= roundtrip<dirac_msgs::${_t}>();\n")
  endforeach()
  file(CONFIGURE OUTPUT ${CHECK_CPP} CONTENT "${_inc}#include <vector>
template <class T> static bool roundtrip() {
  T a{};
  std::vector<char> buf(a.getEncodedSize());
  T b;
  int n = a.encode(buf.data(), 0, (int)buf.size());
  return n == (int)buf.size() && b.decode(buf.data(), 0, n) == n;
}
int main() {
  bool ok = true;
${_body}  return ok ? 0 : 1;
}
")
  add_executable(check_cpp_types ${CHECK_CPP} ${CPP_HEADER_FILES})
  target_include_directories(check_cpp_types PRIVATE ${GEN})
  target_link_libraries(check_cpp_types PRIVATE lcm-coretypes)
else()
  message(WARNING "No C++ compiler: the generated C++ headers are installed but not compile-checked.")
endif()

# Java: dirac_types.jar lets lcm-spy decode our traffic (CLASSPATH=dirac_types.jar).
find_package(Java COMPONENTS Development)
if(Java_FOUND)
  include(UseJava)
  set(CMAKE_JAVA_COMPILE_FLAGS --release 11)
  add_jar(dirac_types SOURCES ${JAVA_FILES} INCLUDE_JARS lcm-java OUTPUT_NAME dirac_types)
  install_jar(dirac_types DESTINATION dirac_msgs/java)
else()
  message(WARNING
    "Java (javac + jar) not found: dirac_types.jar (for lcm-spy) is NOT built. "
    "Install a JDK (e.g. `make deps`, or apt-get install default-jdk-headless) and reinstall.")
endif()

# C for robot firmware: the CAN frames of hal/robot.dbc (the can HAL's), as
# cantools generate_c_source writes them (pack/unpack, encode/decode per signal,
# frame ids of robot 0: a robot ORs its id in). Compiled here, installed beside
# the LCM headers (dirac_msgs/include/dirac_can.h, dirac_msgs/src/dirac_can.c).
find_package(Python COMPONENTS Interpreter REQUIRED)
set(DBC ${CMAKE_CURRENT_SOURCE_DIR}/hal/robot.dbc)
set(CAN_GEN ${CMAKE_CURRENT_BINARY_DIR}/gen_can)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DBC})
add_custom_command(
  OUTPUT ${CAN_GEN}/dirac_can.h ${CAN_GEN}/dirac_can.c
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CAN_GEN}
  COMMAND ${Python_EXECUTABLE} -m cantools generate_c_source --database-name dirac_can -o ${CAN_GEN} ${DBC}
  DEPENDS ${DBC}
  VERBATIM)
add_library(dirac_can_c STATIC ${CAN_GEN}/dirac_can.c)
target_include_directories(dirac_can_c PUBLIC ${CAN_GEN})
install(FILES ${CAN_GEN}/dirac_can.h DESTINATION dirac_msgs/include)
install(FILES ${CAN_GEN}/dirac_can.c DESTINATION dirac_msgs/src)

# The simulator's huge-page arena allocator (native/hugearena.c; dirac/sim/arenas.py
# loads it with ctypes): plain C and libc, no Python headers, so one build serves
# every CPython. Linux only (madvise MADV_HUGEPAGE); elsewhere it is not built and
# arenas.install() says so.
if(CMAKE_SYSTEM_NAME STREQUAL "Linux")
  add_library(dirac_hugearena SHARED native/hugearena.c)
  target_compile_options(dirac_hugearena PRIVATE -O2 -Wall -Wextra -Werror)
  install(TARGETS dirac_hugearena LIBRARY DESTINATION dirac_native)
endif()
