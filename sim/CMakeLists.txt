# sim/: MuJoCo 2.2 environments, offscreen rendering (OSMesa), datasets, and their tools.
#
# GL: binaries link exactly one GL platform, OSMesa. MuJoCo 2.2 (Debian's libmujoco links no GL library)
# resolves GL through whichever platform is loaded; with libEGL loaded an OSMesa context cannot load GL.
find_package(mujoco REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)

add_library(sparseplan_sim
  mujoco_runtime.cc
  renderer.cc
  mujoco_env.cc
  point_maze.cc
  wall.cc
  pusher_env.cc
  push_t.cc
  block_push.cc
  planar_push.cc
  env_registry.cc
  policy.cc
  experts.cc
)
target_include_directories(sparseplan_sim PUBLIC ${PROJECT_SOURCE_DIR})
# The default assets folder; binaries accept a runtime override (--assets / SPARSEPLAN_SIM_ASSETS) and
# prefer the installed copy (share/sparseplan/sim/assets, cli/installed_data.h) when there is one.
target_compile_definitions(sparseplan_sim PRIVATE SPARSEPLAN_SIM_ASSETS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/assets")
# Episode starts, goals and policies draw from the engine's Rng (core/ops/rng.h).
target_link_libraries(sparseplan_sim
  PUBLIC mujoco::mujoco sparseplan_ops absl::status absl::statusor absl::strings
  PRIVATE PkgConfig::OSMESA)

# Datasets: sharded safetensors (core/io) + dataset.json.
add_library(sparseplan_sim_data
  dataset_format.cc
  dataset_writer.cc
  dataset_reader.cc
  datagen.cc
)
target_include_directories(sparseplan_sim_data PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_sim_data PUBLIC sparseplan_sim sparseplan_io nlohmann_json::nlohmann_json
  absl::str_format Threads::Threads)

find_package(CLI11 REQUIRED)
add_executable(sparseplan-datagen datagen_main.cc)
target_link_libraries(sparseplan-datagen PRIVATE sparseplan_sim_data sparseplan_cli_support)

# The episode viewer (OpenCV for PNG and MP4 output). OpenCV's libraries pull in libGLX but no EGL, which
# leaves OSMesa the only GL platform MuJoCo can find (checked: frames render identically).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
add_library(sparseplan_sim_viewer episode_viewer.cc)
target_include_directories(sparseplan_sim_viewer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sparseplan_sim_viewer PUBLIC absl::status absl::strings
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)
add_executable(sparseplan-viewer viewer_main.cc)
target_link_libraries(sparseplan-viewer PRIVATE sparseplan_sim_viewer sparseplan_sim_data sparseplan_cli_support)
