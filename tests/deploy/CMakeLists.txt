# deploy/: Kubernetes manifests, compose file and Dockerfile against the real server binary.
add_test(NAME deploy_manifests_test
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/deploy_test.py
          --server $<TARGET_FILE:sparseplan-server> --cli $<TARGET_FILE:sparseplan>
          --repo ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_manifests_test PROPERTIES TIMEOUT 180 LABELS deploy
                     ENVIRONMENT PYTHONDONTWRITEBYTECODE=1)
