"""Stand-ins for DINO-WM's model classes (same attribute names, hence the same state_dict keys), used by
test_export_dinowm.py to pickle whole modules the way DINO-WM checkpoints do. Not the original code."""
