# A project outside the sparseplan tree, built by tests/install/install_test.py against an installed
# sparseplan (CMAKE_PREFIX_PATH=<prefix>): what a robot's own C++ code does to use the client.
cmake_minimum_required(VERSION 3.25)
project(sparseplan_consumer LANGUAGES CXX)

find_package(sparseplan 0.1 CONFIG REQUIRED)

add_executable(sparseplan-consumer consumer.cc)
target_link_libraries(sparseplan-consumer PRIVATE sparseplan::client)
