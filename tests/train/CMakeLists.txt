# tests/train: the trainer (libtorch). Built only with SPARSEPLAN_BUILD_TRAINER.
sparseplan_test(train_grouped_mask_test SOURCES grouped_mask_test.cc LIBS sparseplan_train LABELS train)
sparseplan_test(train_export_parity_test SOURCES export_parity_test.cc LIBS sparseplan_train LABELS train)
sparseplan_test(train_training_test SOURCES training_test.cc LIBS sparseplan_train LABELS train)
set_tests_properties(train_training_test PROPERTIES TIMEOUT 900)
foreach(t train_grouped_mask_test train_export_parity_test train_training_test)
  target_precompile_headers(${t} PRIVATE <torch/torch.h>)
endforeach()
