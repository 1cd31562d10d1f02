# tests/imagine
