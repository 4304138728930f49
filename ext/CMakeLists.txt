cmake_minimum_required(VERSION 3.18)
project(taskspace_loop LANGUAGES CXX)

# The compiled closed loop of taskspace, built against the pin wheel's C++:
# headers and libpinocchio_default under site-packages/cmeel.prefix.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import cmeel, os; print(os.path.dirname(os.path.dirname(cmeel.__file__)))"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE SITE_PACKAGES
  RESULT_VARIABLE CMEEL_FOUND)
if(NOT CMEEL_FOUND EQUAL 0)
  message(FATAL_ERROR "taskspace_loop needs the pin wheel (cmeel): pip install pin cmeel-eigen")
endif()
set(CMEEL_PREFIX "${SITE_PACKAGES}/cmeel.prefix")
find_path(EIGEN_INCLUDE Eigen/Core PATHS "${CMEEL_PREFIX}/include/eigen3" NO_DEFAULT_PATH)
if(NOT EIGEN_INCLUDE)
  message(FATAL_ERROR "Eigen headers not found under ${CMEEL_PREFIX}: pip install cmeel-eigen")
endif()
find_library(PINOCCHIO_LIB pinocchio_default PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
find_library(BOOST_SER_LIB boost_serialization PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)

# The Pinocchio calls sit in their own translation units (pin_ops.hpp): editing the loop
# then rebuilds only loop.cpp (tens of seconds instead of minutes).
nanobind_add_module(_loop NB_STATIC src/loop.cpp src/pin_alg.cpp src/pin_io.cpp)
target_include_directories(_loop SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${EIGEN_INCLUDE}")
# The definitions pinocchio's CMake config gives its users (explicit template
# instantiation in libpinocchio_default: the algorithms are not recompiled here).
target_compile_definitions(_loop PRIVATE
  PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
  BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
  BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
# No -ffast-math, no -march=native, no FMA contraction: results must match the Python loop.
target_compile_options(_loop PRIVATE -O2 -ffp-contract=off)
target_link_libraries(_loop PRIVATE "${PINOCCHIO_LIB}" "${BOOST_SER_LIB}")
# Found at run time next to the module (site-packages/taskspace_loop/) or where it was built.
set_target_properties(_loop PROPERTIES
  INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;${CMEEL_PREFIX}/lib"
  BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _loop LIBRARY DESTINATION taskspace_loop)
