# tests/io: file formats (safetensors, model config, bundles).
sparseplan_test(safetensors_test SOURCES safetensors_test.cc LIBS sparseplan_io)
