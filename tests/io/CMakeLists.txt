# tests/io: file formats (safetensors, model config, bundles).
sparseplan_test(safetensors_test SOURCES safetensors_test.cc LIBS sparseplan_io)
sparseplan_test(model_config_test SOURCES model_config_test.cc LIBS sparseplan_core)
sparseplan_test(model_bundle_test SOURCES model_bundle_test.cc LIBS sparseplan_core)
