cmake_minimum_required(VERSION 3.10)
project(topo_em)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra -Wpedantic)

set(TOPO_EM_CATKIN_COMPONENTS
  roscpp nodelet pluginlib std_msgs sensor_msgs geometry_msgs nav_msgs visualization_msgs
  diagnostic_msgs diagnostic_updater dynamic_reconfigure tf2 tf2_ros tf2_msgs tf2_geometry_msgs
  laser_geometry message_filters rosbag rviz message_generation)
find_package(catkin REQUIRED COMPONENTS ${TOPO_EM_CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(YAML_CPP REQUIRED yaml-cpp)

add_message_files(FILES Feature.msg Observation.msg TopoState.msg TopoMap.msg State.msg PlaceLabel.msg)
add_service_files(FILES SaveMap.srv LoadMap.srv)
generate_messages(DEPENDENCIES std_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES topo_em_core topo_em_io topo_em_nodelets
  CATKIN_DEPENDS roscpp nodelet std_msgs sensor_msgs geometry_msgs message_runtime
  DEPENDS EIGEN3)

# --- Core: Eigen + STL only. No catkin include directories, so a stray ROS include fails to compile.
add_library(topo_em_core
  src/core/gaussian.cpp
  src/core/topo_map.cpp)
target_include_directories(topo_em_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> ${EIGEN3_INCLUDE_DIR})

# --- Files: map YAML (yaml-cpp) and CARMEN logs (zlib). Still ROS-free.
# (sources are added as they land)

# --- ROS glue: conversions, parameters, nodelets.
include_directories(include ${catkin_INCLUDE_DIRS})

# === rviz plugins (owned by the rviz section; begin) ===
# === rviz plugins (end) ===

#############
## Install ##
#############
install(TARGETS topo_em_core
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

#############
## Testing ##
#############
if(CATKIN_ENABLE_TESTING)
  # catkin_add_gtest links gtest without a main(); every test binary gets ours.
  add_library(topo_em_test_main STATIC EXCLUDE_FROM_ALL test/test_main.cpp)
  target_link_libraries(topo_em_test_main ${GTEST_LIBRARIES})
  function(topo_em_add_gtest name)
    catkin_add_gtest(${name} ${ARGN})
    if(TARGET ${name})
      target_link_libraries(${name} topo_em_test_main)
      add_dependencies(tests ${name})
    endif()
  endfunction()

  topo_em_add_gtest(test_gaussian test/core/test_gaussian.cpp)
  target_link_libraries(test_gaussian topo_em_core)
endif()
