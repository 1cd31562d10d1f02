# tests/model: preprocessing, encoder, predictor, embedders, world model and rollouts on seeded random bundles
# of the small preset (fast, deterministic; tests/reference compares against PyTorch).
sparseplan_test(model_preprocess_test SOURCES preprocess_test.cc LIBS sparseplan_core)
sparseplan_test(model_vit_encoder_test SOURCES vit_encoder_test.cc LIBS sparseplan_core)
sparseplan_test(model_predictor_test SOURCES predictor_test.cc LIBS sparseplan_core)
sparseplan_test(model_embedders_test SOURCES embedders_test.cc LIBS sparseplan_core)
sparseplan_test(model_world_model_test SOURCES world_model_test.cc LIBS sparseplan_core)
sparseplan_test(model_rollout_test SOURCES rollout_test.cc LIBS sparseplan_core)
sparseplan_test(model_cls_model_test SOURCES cls_model_test.cc LIBS sparseplan_core)
