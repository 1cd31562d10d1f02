# tools/: thin command-line programs over the engine.
