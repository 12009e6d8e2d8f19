cmake_minimum_required(VERSION 3.10)
project(topo_em)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
add_compile_options(-Wall -Wextra -Wpedantic)

set(TOPO_EM_CATKIN_COMPONENTS
  roscpp nodelet pluginlib std_msgs sensor_msgs geometry_msgs nav_msgs
  diagnostic_msgs diagnostic_updater dynamic_reconfigure tf2 tf2_ros tf2_msgs tf2_geometry_msgs
  message_filters rosbag rviz message_generation)
find_package(catkin REQUIRED COMPONENTS ${TOPO_EM_CATKIN_COMPONENTS})
find_package(Eigen3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(YAML_CPP REQUIRED yaml-cpp)

catkin_python_setup()

add_message_files(FILES Feature.msg Observation.msg TopoState.msg LineageEntry.msg TopoMap.msg State.msg PlaceLabel.msg)
add_service_files(FILES SaveMap.srv LoadMap.srv)
generate_messages(DEPENDENCIES std_msgs)
generate_dynamic_reconfigure_options(cfg/Mapper.cfg)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES topo_em_core topo_em_io topo_em_ros topo_em_nodelets
  CATKIN_DEPENDS roscpp nodelet std_msgs sensor_msgs geometry_msgs message_runtime
  DEPENDS EIGEN3)

# --- Core: Eigen + STL only. No catkin include directories, so a stray ROS include fails to compile.
add_library(topo_em_core
  src/core/gaussian.cpp
  src/core/topo_map.cpp
  src/core/em.cpp
  src/core/em_kernels.cpp
  src/core/dynamic_em.cpp
  src/core/autocorrelation.cpp
  src/core/marginal_whitener.cpp
  src/core/transitions.cpp
  src/core/state_matching.cpp
  src/core/graph_edges.cpp
  src/core/online_mapper.cpp
  src/core/hmm.cpp
  src/core/free_area.cpp
  src/core/features.cpp
  src/core/stamp_sync.cpp
  src/core/carmen.cpp)
target_include_directories(topo_em_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> ${EIGEN3_INCLUDE_DIR})

# --- Files: map YAML (yaml-cpp) and CARMEN logs (zlib). Still ROS-free.
add_library(topo_em_io
  src/io/map_file.cpp
  src/io/carmen_file.cpp)
target_include_directories(topo_em_io PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_include_directories(topo_em_io PRIVATE ${YAML_CPP_INCLUDE_DIRS})
target_link_libraries(topo_em_io topo_em_core ${YAML_CPP_LIBRARIES} ZLIB::ZLIB)

# --- ROS glue: conversions, parameters, nodelets.
add_library(topo_em_ros
  src/ros/conversions.cpp
  src/ros/params.cpp)
target_include_directories(topo_em_ros PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(topo_em_ros topo_em_core ${catkin_LIBRARIES})
add_dependencies(topo_em_ros ${PROJECT_NAME}_generate_messages_cpp)

add_library(topo_em_nodelets
  src/ros/features_nodelet.cpp
  src/ros/mapper_nodelet.cpp
  src/ros/localizer_nodelet.cpp)
target_link_libraries(topo_em_nodelets topo_em_ros topo_em_io ${catkin_LIBRARIES})
add_dependencies(topo_em_nodelets ${PROJECT_NAME}_generate_messages_cpp ${PROJECT_NAME}_gencfg)

# --- Tools: the offline pipeline (bags and CARMEN logs, no master), the simulator, the plot.
add_library(topo_em_offline
  src/tools/offline_pipeline.cpp
  src/tools/metrics.cpp)
target_include_directories(topo_em_offline PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
target_include_directories(topo_em_offline PRIVATE ${YAML_CPP_INCLUDE_DIRS})
target_link_libraries(topo_em_offline topo_em_core topo_em_io ${YAML_CPP_LIBRARIES})
add_executable(topo_em_offline_tool src/tools/offline.cpp)
set_target_properties(topo_em_offline_tool PROPERTIES OUTPUT_NAME offline)
target_include_directories(topo_em_offline_tool PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(topo_em_offline_tool topo_em_offline topo_em_ros ${catkin_LIBRARIES})
add_dependencies(topo_em_offline_tool ${PROJECT_NAME}_generate_messages_cpp)
# CARMEN logs (.log/.gz) -> rosbag: LaserScan, odometry, tf, ground-truth pose, labels.
add_executable(topo_em_carmen_to_bag src/tools/carmen_to_bag.cpp)
set_target_properties(topo_em_carmen_to_bag PROPERTIES OUTPUT_NAME carmen_to_bag)
target_include_directories(topo_em_carmen_to_bag PRIVATE include ${catkin_INCLUDE_DIRS})
target_link_libraries(topo_em_carmen_to_bag topo_em_io ${catkin_LIBRARIES})
add_dependencies(topo_em_carmen_to_bag ${PROJECT_NAME}_generate_messages_cpp)
catkin_install_python(PROGRAMS src/tools/simulate src/tools/plot_states.py src/tools/static_tf
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# --- Benchmarks (not tests): cmake -DTOPO_EM_BENCHMARKS=ON, or bench/run_all.sh.
option(TOPO_EM_BENCHMARKS "Build the benchmarks under bench/" OFF)
if(TOPO_EM_BENCHMARKS)
  foreach(b features localizer mapper)
    add_executable(bench_${b} bench/bench_${b}.cpp)
    target_link_libraries(bench_${b} topo_em_core)
  endforeach()
  # 10^6 observations through mapper + localizer; the three nodelets in one process.
  add_executable(bench_soak bench/soak.cpp)
  target_link_libraries(bench_soak topo_em_offline)
  add_executable(bench_pipeline bench/bench_pipeline.cpp)
  target_include_directories(bench_pipeline PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(bench_pipeline ${catkin_LIBRARIES})
  add_dependencies(bench_pipeline ${PROJECT_NAME}_generate_messages_cpp)
endif()

# === rviz plugins (owned by the rviz section; begin) ===
# Palette and node placement: no Qt, no ROS, unit-tested without rviz.
add_library(topo_em_rviz_support STATIC
  src/rviz/palette.cpp
  src/rviz/node_placement.cpp
  src/rviz/map_classifier.cpp)
target_include_directories(topo_em_rviz_support PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>)
set_target_properties(topo_em_rviz_support PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(topo_em_rviz_support topo_em_core)

find_package(Qt5 REQUIRED COMPONENTS Widgets)
# Headers are listed so that AUTOMOC finds their Q_OBJECTs (they live in include/, not beside the sources).
add_library(topo_em_rviz
  include/topo_em/rviz/state_pose_display.h
  include/topo_em/rviz/state_trajectory_display.h
  include/topo_em/rviz/topo_map_display.h
  src/rviz/state_pose_display.cpp
  src/rviz/state_trajectory_display.cpp
  src/rviz/state_trajectory_visual.cpp
  src/rviz/topo_map_display.cpp
  src/rviz/topo_map_visual.cpp)
set_target_properties(topo_em_rviz PROPERTIES AUTOMOC ON)
# rviz's headers use boost signals, whose "signals"/"slots" clash with Qt's keywords.
target_compile_definitions(topo_em_rviz PRIVATE QT_NO_KEYWORDS)
# SYSTEM: Ogre's headers are not -Wpedantic clean.
target_include_directories(topo_em_rviz PUBLIC include)
target_include_directories(topo_em_rviz SYSTEM PUBLIC ${catkin_INCLUDE_DIRS})
target_link_libraries(topo_em_rviz topo_em_rviz_support topo_em_core ${catkin_LIBRARIES} Qt5::Widgets)
add_dependencies(topo_em_rviz ${PROJECT_NAME}_generate_messages_cpp)
install(TARGETS topo_em_rviz
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES plugin_description.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
if(CATKIN_ENABLE_TESTING)
  # Headless rviz (Xvfb) with rviz/topo_em.rviz while a generated bag plays: ~25 s.
  catkin_run_tests_target(rviz check rviz-check.xml
    COMMAND "${PROJECT_SOURCE_DIR}/test/rviz/run_rviz_check.sh --out ${PROJECT_BINARY_DIR}/rviz_check --junit ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rviz-check.xml"
    DEPENDENCIES topo_em_rviz ${PROJECT_NAME}_generate_messages_py)
  # The user's live run: the demo bag once through demo.launch rviz:=true (300 s of bag at
  # rate 1), a screenshot at its end; ~6 min.
  catkin_run_tests_target(rviz demo_check rviz-demo-check.xml
    COMMAND "${PROJECT_SOURCE_DIR}/test/rviz/run_rviz_check.sh --demo --out ${PROJECT_BINARY_DIR}/rviz_demo_check --junit ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rviz-demo-check.xml"
    DEPENDENCIES topo_em_rviz topo_em_nodelets ${PROJECT_NAME}_generate_messages_py)
endif()
# === rviz plugins (end) ===

#############
## Install ##
#############
install(TARGETS topo_em_core topo_em_io topo_em_ros topo_em_nodelets topo_em_offline topo_em_offline_tool
  topo_em_carmen_to_bag
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

#############
## Testing ##
#############
if(CATKIN_ENABLE_TESTING)
  # catkin_add_gtest links gtest without a main(); every test binary gets ours.
  add_library(topo_em_test_main STATIC EXCLUDE_FROM_ALL test/test_main.cpp)
  target_link_libraries(topo_em_test_main ${GTEST_LIBRARIES})
  # The shared robot data for tests that need it (test/shared_data.h): skipped with a message
  # where it is absent. From the checkout's real path: the workspace reaches it through symlinks.
  get_filename_component(TOPO_EM_REAL_PACKAGE_XML "${PROJECT_SOURCE_DIR}/package.xml" REALPATH)
  get_filename_component(TOPO_EM_REAL_SOURCE_DIR "${TOPO_EM_REAL_PACKAGE_XML}" DIRECTORY)
  get_filename_component(TOPO_EM_DEFAULT_DATA_DIR "${TOPO_EM_REAL_SOURCE_DIR}/../shared/data" ABSOLUTE)
  target_compile_definitions(topo_em_test_main PUBLIC TOPO_EM_DEFAULT_DATA_DIR="${TOPO_EM_DEFAULT_DATA_DIR}")
  function(topo_em_add_gtest name)
    catkin_add_gtest(${name} ${ARGN})
    if(TARGET ${name})
      target_link_libraries(${name} topo_em_test_main)
      add_dependencies(tests ${name})
    endif()
  endfunction()

  # Core (no ROS).
  foreach(t gaussian em em_kernels dynamic_em autocorrelation marginal_whitener online_mapper transitions state_matching graph_edges hmm free_area features stamp_sync worker_priority)
    topo_em_add_gtest(test_${t} test/core/test_${t}.cpp)
    target_link_libraries(test_${t} topo_em_core)
  endforeach()
  foreach(t map_file carmen carmen_stamps real_sensor_data fuzz_regressions)
    topo_em_add_gtest(test_${t} test/core/test_${t}.cpp)
    target_link_libraries(test_${t} topo_em_io)
  endforeach()

  # ROS glue without a master.
  topo_em_add_gtest(test_palette test/core/test_palette.cpp)
  target_link_libraries(test_palette topo_em_rviz_support)
  topo_em_add_gtest(test_node_placement test/core/test_node_placement.cpp)
  target_link_libraries(test_node_placement topo_em_rviz_support)
  topo_em_add_gtest(test_map_classifier test/core/test_map_classifier.cpp)
  target_link_libraries(test_map_classifier topo_em_rviz_support)

  topo_em_add_gtest(test_conversions test/ros/test_conversions.cpp)
  target_link_libraries(test_conversions topo_em_ros)

  # Wiring: launch files parse, the nodelets run together in one manager.
  find_package(rostest REQUIRED)
  find_package(roslaunch REQUIRED)
  roslaunch_add_file_check(launch/pipeline.launch)
  roslaunch_add_file_check(launch/demo.launch bag:=demo.bag)
  add_rostest(test/ros/pipeline.test)
  # The demo end to end: a simulated bag of the paper's experiment through the nodelets.
  add_rostest(test/ros/demo.test)
  # Malformed scans and sonar, bursts, time going back, a sensor vanishing: the manager survives.
  add_rostest(test/ros/bad_input.test)
  # Robot presets (launch/robots/): every one and every Pioneer variant parses; each runs end to
  # end on the simulator's bag of that robot (simulate --robot NAME), ~15 s each.
  foreach(robot pioneer3dx_rosaria pioneer3at_rosaria laser_only sonar_only stage)
    roslaunch_add_file_check(launch/robots/${robot}.launch)
    add_rostest(test/ros/robot.test ARGS robot:=${robot})
  endforeach()
  foreach(robot pioneer3dx_rosaria pioneer3at_rosaria)
    roslaunch_add_file_check(launch/robots/${robot}.launch rear_sonar:=true)
    roslaunch_add_file_check(launch/robots/${robot}.launch sonar_format:=pointcloud2)
    roslaunch_add_file_check(launch/robots/${robot}.launch rear_sonar:=true sonar_format:=pointcloud2)
  endforeach()
  # Live runs repeat: one bag played twice (1x, then 2x under CPU load), identical maps.
  add_rostest(test/ros/repeat.test)
  # The same on the paper preset, which reads the sonar: issue 16's race (a sonar message of a
  # scan's stamp arriving after the scan) through the shipped pipeline, ~80 s.
  add_rostest(test/ros/repeat.test ARGS config_dir:=${PROJECT_SOURCE_DIR}/launch/config/paper)
  # Only the sensors a selected feature uses (or publish_on, for its stamps) are subscribed, ~5 s.
  add_rostest(test/ros/sensors.test)
  # A sensor falling silent and the clock going back (sim time), timer and publish_on modes, ~15 s.
  add_rostest(test/ros/clock.test)
  # Each nodelet on a bad configuration: one FATAL that says why, no output topic, ~20 s.
  add_rostest(test/ros/bad_config.test)
  # The mapper's ~sample_size and ~covariance_type through dynamic_reconfigure, ~5 s.
  add_rostest(test/ros/reconfigure.test)

  # CARMEN importer (the test compiles the tool's source itself, without its main()).
  topo_em_add_gtest(test_carmen_to_bag test/ros/test_carmen_to_bag.cpp)
  target_include_directories(test_carmen_to_bag PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_carmen_to_bag topo_em_io ${catkin_LIBRARIES})
  add_dependencies(test_carmen_to_bag ${PROJECT_NAME}_generate_messages_cpp)
  target_compile_definitions(test_carmen_to_bag PRIVATE TOPO_EM_NO_MAIN)

  # Offline tool.
  topo_em_add_gtest(test_metrics test/core/test_metrics.cpp)
  target_link_libraries(test_metrics topo_em_offline)
  topo_em_add_gtest(test_offline_pipeline test/core/test_offline_pipeline.cpp)
  target_link_libraries(test_offline_pipeline topo_em_offline)
  # launch/config/*.yaml against the compiled defaults (param_tables.h), key by key.
  topo_em_add_gtest(test_shipped_defaults test/core/test_shipped_defaults.cpp)
  target_include_directories(test_shipped_defaults PRIVATE ${YAML_CPP_INCLUDE_DIRS})
  target_link_libraries(test_shipped_defaults topo_em_offline ${YAML_CPP_LIBRARIES})
  # Its YAML readers against the nodelets' rosparam readers (needs a master).
  add_rostest_gtest(test_offline_params test/ros/offline_params.test test/ros/test_offline_params.cpp)
  target_link_libraries(test_offline_params topo_em_offline topo_em_nodelets ${catkin_LIBRARIES})
  add_dependencies(tests test_offline_params)
  # The nodelets' messages reach the others in their manager without serialisation (pointers).
  add_rostest_gtest(test_zero_copy test/ros/zero_copy.test test/ros/test_zero_copy.cpp)
  target_include_directories(test_zero_copy PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(test_zero_copy topo_em_offline ${catkin_LIBRARIES})
  add_dependencies(test_zero_copy ${PROJECT_NAME}_generate_messages_cpp topo_em_nodelets)

  # The offline tool on cut-off bags (unindexed, truncated, .bag.active: message and exit code)
  # and on a RosAria bag without its sonar_frame tf (--static-tf).
  catkin_run_tests_target(pyunit test_offline_bags pyunit-test_offline_bags.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/ros/test_offline_bags.py --offline ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/offline --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_offline_bags.xml"
    DEPENDENCIES topo_em_offline_tool ${PROJECT_NAME}_generate_messages_py)
  # Simulator robot presets and the launch presets' features configs.
  catkin_run_tests_target(pyunit test_robots pyunit-test_robots.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/sim/test_robots.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_robots.xml"
    DEPENDENCIES ${PROJECT_NAME}_generate_messages_py)
  # Simulator (Python unittest, JUnit XML through rosunit).
  catkin_run_tests_target(pyunit test_simulator pyunit-test_simulator.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/sim/test_simulator.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_simulator.xml"
    DEPENDENCIES ${PROJECT_NAME}_generate_messages_py)
  # Floor-plan worlds (simulate --map); its last test runs the offline tool, built first.
  catkin_run_tests_target(pyunit test_floorplan pyunit-test_floorplan.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/sim/test_floorplan.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_floorplan.xml"
    DEPENDENCIES ${PROJECT_NAME}_generate_messages_py topo_em_offline_tool)
  # package.xml against the installed Python's imports and CMakeLists.txt's find_package()s.
  catkin_run_tests_target(pyunit test_package_manifest pyunit-test_package_manifest.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/ros/test_package_manifest.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_package_manifest.xml")
  # The EM benchmark's best-of-rounds summary (bench/em_bench_summary.py).
  catkin_run_tests_target(pyunit test_em_bench_summary pyunit-test_em_bench_summary.xml
    COMMAND "/usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/bench/test_em_bench_summary.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pyunit-test_em_bench_summary.xml")
endif()
