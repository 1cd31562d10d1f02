# tools/: thin command-line programs over the engine (flags are parsed only here).
find_package(CLI11 CONFIG REQUIRED)

add_executable(sparseplan-engine engine_main.cc)
target_link_libraries(sparseplan-engine PRIVATE sparseplan_core sparseplan_cli_support nlohmann_json::nlohmann_json)
