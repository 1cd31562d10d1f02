# tests/imagine: token subsets and the selectors that pick them each planning step.
sparseplan_test(imagine_token_subset_test SOURCES token_subset_test.cc LIBS sparseplan_core)
sparseplan_test(imagine_selectors_test SOURCES selectors_test.cc LIBS sparseplan_core)
