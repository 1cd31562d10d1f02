#!/usr/bin/python3
"""Tests tools/dinowm_export/hydra_config.py (the hydra.yaml reader) on the hydra.yaml a DINO-WM run writes.

    test_dinowm_hydra_config.py [unittest args]
"""

import os
import shutil
import tempfile
import unittest

import export_test_base  # noqa: F401  (puts tools/dinowm_export on sys.path)
import hydra_config  # noqa: E402
from dinowm_synthetic import Spec


class HydraParserTest(unittest.TestCase):
    def test_minimal_parser_matches_pyyaml(self):
        text = Spec().hydra_text()
        minimal = hydra_config.parse_minimal_yaml(text)
        try:
            import yaml
        except ImportError:  # pragma: no cover
            yaml = None
        if yaml is not None:
            self.assertEqual(minimal, yaml.safe_load(text))
        self.assertEqual(minimal["predictor"]["mlp_dim"], 64)
        self.assertEqual(minimal["env"]["args"], {})
        self.assertEqual(minimal["env"]["dataset"]["n_rollout"], None)
        self.assertEqual(minimal["defaults"], ["_self_", {"env": "point_maze"}, {"encoder": "dino"}])
        self.assertEqual(minimal["saved_folder"], "/checkpoint/outputs/point_maze")

    def test_interpolation_resolved(self):
        path = os.path.join(tempfile.mkdtemp(), "hydra.yaml")
        with open(path, "w") as f:
            f.write(Spec().hydra_text())
        for force in (False, True):
            cfg = hydra_config.load_hydra(path, force_minimal=force)
            self.assertEqual(cfg["model"]["num_hist"], 3)
            self.assertEqual(cfg["model"]["image_size"], 64)
            self.assertEqual(cfg["env"]["dataset"]["data_path"], "${oc.env:DATASET_DIR}/point_maze")
        shutil.rmtree(os.path.dirname(path))


if __name__ == "__main__":
    unittest.main(verbosity=2)
