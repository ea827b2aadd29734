cmake_minimum_required(VERSION 3.8)
project(vineprune_bringup NONE)

find_package(ament_cmake REQUIRED)

# launch-only: the vineprune node itself is the `vineprune` command of the Python package (pip install .[ros])
install(DIRECTORY launch config DESTINATION share/${PROJECT_NAME})

ament_package()
